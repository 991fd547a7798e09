"""Deprecated location: moved to agents.tuning.tune; this re-export stays for compatibility."""

from agents.tuning.tune import *  # noqa: F403
