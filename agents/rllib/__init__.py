"""Deprecated location: moved to agents.training.rllib; this re-export stays for compatibility."""

from agents.training.rllib import *  # noqa: F403
