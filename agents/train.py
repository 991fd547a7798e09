"""Deprecated location: moved to agents.training.train; this re-export stays for compatibility."""

from agents.training.train import *  # noqa: F403
