"""The README's own lines: default formations for any number of followers."""

from __future__ import annotations

import numpy as np
import pytest

import vfl_env
from tests.clients.conftest import FORMATION


def test_the_readme_wedge_line_runs():
    env = FORMATION.parallel_env(n_followers=5, formation="wedge")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert len(obs) == 5


@pytest.mark.parametrize("formation", ["chain", "wedge"])
@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 12])
def test_default_slots_fit_the_annulus_or_the_error_says_which_n(formation, n):
    try:
        config = vfl_env.make_config(n_followers=n, formation=formation)
    except ValueError as exc:  # allowed only with a message naming the limit and the way out
        message = str(exc)
        assert "n_followers" in message and "desired" in message, message
        return
    sep = np.linalg.norm(config.slots, axis=-1)
    assert np.all((sep > config.r_min) & (sep < config.r_max))


def test_the_readme_wedge_command_runs(capsys):
    pytest.importorskip("stable_baselines3", reason="vfl evaluate needs the train extra")
    from agents.cli import main

    code = main(["evaluate", "--n-followers", "5", "--formation", "wedge", "--policies", "observer",
                 "--maneuvers", "paper", "--seeds", "1", "--noise", "0", "--max-steps", "60",
                 "--no-progress-bar"])
    assert code == 0
    assert "| observer | 0 |" in capsys.readouterr().out
