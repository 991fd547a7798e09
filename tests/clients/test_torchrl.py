"""TorchRL (and so BenchMARL): what a user builds from the id, the env object and the PettingZoo env."""

from __future__ import annotations

import gymnasium as gym
import pytest
from gymnasium.vector import AutoresetMode

from tests.clients.conftest import ENV_ID, FORMATION

torchrl_envs = pytest.importorskip("torchrl.envs", reason="TorchRL is not installed (make test-clients)")


def test_gymenv_from_the_id():
    """``GymEnv(id)`` passes ``frameskip`` first and retries without it only on Python's own wording."""
    env = torchrl_envs.GymEnv(ENV_ID)
    torchrl_envs.check_env_specs(env)
    rollout = env.rollout(20)
    assert rollout["next", "reward"].shape == (20, 1)


def test_gymwrapper_on_the_single_env():
    env = torchrl_envs.GymWrapper(gym.make(ENV_ID))
    torchrl_envs.check_env_specs(env)


def test_gymwrapper_on_the_vector_env():
    """TorchRL wants SAME_STEP (or DISABLED) autoreset; the info arrays must become specs."""
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP)
    env = torchrl_envs.GymWrapper(venv)
    torchrl_envs.check_env_specs(env)
    assert env.rollout(10)["next", "reward"].shape == (3, 10, 1)


def test_pettingzoo_wrapper_on_the_formation():
    """``PettingZooWrapper`` builds specs from the first info dict: every value must be numeric."""
    env = torchrl_envs.PettingZooWrapper(FORMATION.parallel_env(n_followers=3), use_mask=True)
    torchrl_envs.check_env_specs(env)
    rollout = env.rollout(10)
    assert rollout.batch_size[0] == 10
