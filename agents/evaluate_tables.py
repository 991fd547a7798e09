"""Deprecated location: moved to agents.benchmark.results; this re-export stays for compatibility."""

from agents.benchmark.results import *  # noqa: F403
