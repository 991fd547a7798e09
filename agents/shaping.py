"""Deprecated location: moved to agents.training.shaping; this re-export stays for compatibility."""

from agents.training.shaping import *  # noqa: F403
