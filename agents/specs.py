"""Deprecated location: moved to agents.policies.specs; this re-export stays for compatibility."""

from agents.policies.specs import *  # noqa: F403
