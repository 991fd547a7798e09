"""Deprecated location: moved to agents.policies.wrappers; this re-export stays for compatibility."""

from agents.policies.wrappers import *  # noqa: F403
