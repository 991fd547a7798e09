"""Deprecated location: moved to agents.benchmark.harness; this re-export stays for compatibility."""

from agents.benchmark.harness import *  # noqa: F403
