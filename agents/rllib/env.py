"""Deprecated location: moved to agents.training.rllib.env; this re-export stays for compatibility."""

from agents.training.rllib.env import *  # noqa: F403
