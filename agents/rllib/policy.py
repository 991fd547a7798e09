"""Deprecated location: moved to agents.policies.rllib; this re-export stays for compatibility."""

from agents.policies.rllib import *  # noqa: F403
