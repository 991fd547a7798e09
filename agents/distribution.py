"""Deprecated location: moved to agents.benchmark.distribution; this re-export stays for compatibility."""

from agents.benchmark.distribution import *  # noqa: F403
