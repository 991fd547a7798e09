"""Collection rules of the whole suite.

Slow tests: the ones that train, or run the ``vfl`` CLI / a fresh interpreter in a subprocess, are
marked ``slow`` by where they live (:data:`SLOW`: a folder, a file or one test's node id) or by the
training fixtures they use (:data:`TRAINING_FIXTURES`); ``make test`` and CI run every test on every
core (pytest-xdist), ``make test-quick`` (``-m "not slow"``) the rest.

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


#: test folders, files and node ids whose tests train or start subprocesses: marked ``slow``
SLOW = ("tests/agents/training/test_train", "tests/agents/policies/test_byo.py", "tests/agents/cli/",
        "tests/agents/paper/test_reproduce.py", "tests/agents/tools/test_soak.py", "tests/render/test_cli.py",
        "tests/clients/", "tests/rllib/test_rllib.py", "tests/agents/tuning/test_tune.py",
        # fresh interpreters: the kernel with the JIT off and on 2 threads, lazy imports
        "tests/sim/test_kernel.py::test_plain_python_kernel_gives_the_compiled_results",
        "tests/sim/test_kernel.py::test_two_threads_give_one_threads_results_bit_for_bit",
        "tests/render/test_api.py::test_renderer_is_imported_lazily",
        "tests/agents/policies/test_saved.py::test_the_shipped_follower_runs_without_importing_torch_or_sb3")
#: fixtures that train a model (tests/agents/conftest.py, tests/agents/policies/test_saved.py): a test
#: using one is marked ``slow``
TRAINING_FIXTURES = {"tiny_run", "tiny_args", "off_policy_run"}


def pytest_collection_modifyitems(config, items):
    import pytest

    root = config.rootpath
    for item in items:
        try:
            where = item.path.relative_to(root).as_posix()
        except ValueError:
            continue
        node = where + item.nodeid[item.nodeid.find("::"):] if "::" in item.nodeid else where
        if node.startswith(SLOW) or TRAINING_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
