"""Without Ray (the default install): the rllib spec and backend say which extra they need."""

from __future__ import annotations

import importlib.util

import pytest

if importlib.util.find_spec("ray") is not None:
    pytest.skip("Ray is installed: tests/rllib/test_rllib.py covers the backend", allow_module_level=True)


def test_rllib_spec_names_the_extra():
    from agents.policies import make_policy
    from vfl_env import formation_v1

    with pytest.raises(ValueError, match="'rllib' extra"):
        make_policy("rllib:runs/rllib", formation_v1.parallel_env(n_followers=2))


def test_rllib_backend_names_the_extra():
    from agents.cli import main

    with pytest.raises(SystemExit, match="'rllib' extra"):
        main(["train", "--backend", "rllib", "--iterations", "1"])


def test_train_help_lists_both_backends(capsys):
    from agents.cli import main

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = capsys.readouterr().out
    assert "--backend {sb3,rllib}" in text and "--env-runners" in text and "--address" in text
