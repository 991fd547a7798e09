"""Doctest collection of the packages (``testpaths`` holds ``agents`` and ``baselines``): modules that
import an optional library at the top are left out when it is not installed (the RLlib backend's envs
need ``ray``, the BenchMARL task ``benchmarl``; ``make test-rllib`` and ``make test-clients`` run
them in venvs of their own)."""

import importlib.util

collect_ignore = []
if importlib.util.find_spec("ray") is None:
    collect_ignore += ["agents/training/rllib/env.py", "agents/training/rllib/vector_env.py",
                       "agents/rllib/env.py"]
if importlib.util.find_spec("benchmarl") is None:
    collect_ignore += ["agents/training/benchmarl_task.py", "agents/benchmarl_task.py"]
