"""Deprecated location: moved to agents.training.benchmarl_task; this re-export stays for compatibility."""

from agents.training.benchmarl_task import *  # noqa: F403
