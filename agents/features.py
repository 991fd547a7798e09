"""Deprecated location: moved to agents.policies.features; this re-export stays for compatibility."""

from agents.policies.features import *  # noqa: F403
