"""Collection rules of the whole suite.

Slow tests: the ones that train, or run the ``vfl`` CLI / a fresh interpreter in a subprocess, are
marked ``slow`` by where they live (:data:`SLOW`); ``make test`` and CI run every test on every core
(pytest-xdist), ``make test-quick`` (``-m "not slow"``) the rest.

Doctest collection of the packages (``testpaths`` holds ``agents`` and ``baselines``): modules that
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


#: test files (and folders) whose tests train or start subprocesses: marked ``slow``
SLOW = ("tests/agents/training/test_train", "tests/agents/policies/test_byo.py", "tests/agents/cli/",
        "tests/agents/paper/test_reproduce.py", "tests/agents/tools/test_soak.py", "tests/render/test_cli.py",
        "tests/clients/", "tests/rllib/test_rllib.py", "tests/agents/tuning/test_tune.py")


def pytest_collection_modifyitems(config, items):
    import pytest

    root = config.rootpath
    for item in items:
        try:
            where = item.path.relative_to(root).as_posix()
        except ValueError:
            continue
        if where.startswith(SLOW):
            item.add_marker(pytest.mark.slow)
