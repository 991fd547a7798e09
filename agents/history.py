"""Deprecated location: moved to agents.policies.history; this re-export stays for compatibility."""

from agents.policies.history import *  # noqa: F403
