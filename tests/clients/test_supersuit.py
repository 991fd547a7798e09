"""SuperSuit's ``concat_vec_envs_v1`` (its documented failure) against the project's own adapter."""

from __future__ import annotations

import numpy as np
import pytest

from tests.clients.conftest import FORMATION

pytest.importorskip("supersuit", reason="SuperSuit is not installed (make test-clients)")
pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is not installed (pip install .[train])")

from stable_baselines3 import PPO  # noqa: E402

PPO_SMALL = {"n_steps": 16, "batch_size": 32, "n_epochs": 1, "device": "cpu"}


def test_supersuit_concat_vec_envs_cannot_be_seeded():
    """SuperSuit 3.11's bug (PITFALLS.md): this is why the project ships its own adapter.  If this
    starts to pass, SuperSuit fixed it: update docs/clients.md."""
    import supersuit as ss  # not a module global: its lazy __getattr__ trips pytest's doctest finder

    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(FORMATION.parallel_env(n_followers=2)),
                                 2, num_cpus=0, base_class="stable_baselines3")
    with pytest.raises(AttributeError, match="seed"):
        PPO("MlpPolicy", venv, seed=0, **PPO_SMALL)


def test_the_project_adapter_trains_reproducibly_from_a_seed():
    from agents.training.vec import ParallelEnvAdapter

    def train():
        venv = ParallelEnvAdapter(lambda: FORMATION.parallel_env(n_followers=2), n_copies=2)
        model = PPO("MlpPolicy", venv, seed=0, **PPO_SMALL)
        model.learn(64)
        return [p.detach().numpy().copy() for p in model.policy.parameters()]

    first, second = train(), train()
    assert all(np.array_equal(a, b) for a, b in zip(first, second))
