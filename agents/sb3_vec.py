"""Deprecated location: moved to agents.training.vec; this re-export stays for compatibility."""

from agents.training.vec import *  # noqa: F403
