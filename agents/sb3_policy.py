"""Deprecated location: moved to agents.policies.sb3; this re-export stays for compatibility."""

from agents.policies.sb3 import *  # noqa: F403
