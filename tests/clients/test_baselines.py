"""The paper's controllers built from whatever vector env a user has: Gymnasium's SyncVectorEnv and
AsyncVectorEnv, the project's VectorEnv, and SB3 VecEnvs (DummyVecEnv, SubprocVecEnv)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy
from tests.clients.conftest import ENV_ID

CONFIG = {"sensing": "pose", "maneuver": "paper"}


def _gym_vector(mode: str):
    return gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, **CONFIG)


def _sb3_vector(kind: str):
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is not installed (.[train])")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}[kind]
    # a subprocess has not imported vfl_env: the "module:id" form imports it there (docs/clients.md)
    env_id = f"vfl_env:{ENV_ID}" if kind == "subproc" else ENV_ID
    return make_vec_env(env_id, n_envs=2, seed=0, env_kwargs=CONFIG, vec_env_cls=cls)


MAKERS = {
    "sync": lambda: _gym_vector("sync"),
    "async": lambda: _gym_vector("async"),
    "vector_entry_point": lambda: _gym_vector("vector_entry_point"),
    "sb3_dummy": lambda: _sb3_vector("dummy"),
    "sb3_subproc": lambda: _sb3_vector("subproc"),
}


@pytest.fixture(scope="module")
def vector_env():
    """``vector_env(kind)``: the vector env of ``kind``, made once for the module (the subprocess kinds
    start their workers once) and closed at its end."""
    made = {}

    def get(kind: str):
        if kind not in made:
            made[kind] = MAKERS[kind]()
        return made[kind]

    yield get
    for venv in made.values():
        venv.close()


@pytest.mark.parametrize("kind", sorted(MAKERS))
@pytest.mark.parametrize("cls", [ObserverLinearPolicy, FeedbackLinearizationPolicy])
def test_from_env_on_a_vector_env_equals_from_env_on_one_env(kind, cls, vector_env):
    venv = vector_env(kind)
    policy = cls.from_env(venv)
    reference = cls.from_env(gym.make(ENV_ID, **CONFIG))
    assert policy.params == reference.params
    obs = venv.reset(seed=0)[0] if kind in ("sync", "async", "vector_entry_point") else venv.reset()
    action, _ = policy.predict(obs, state=None, episode_start=np.ones(2, dtype=bool))
    assert action.shape == (2, 2) and np.all(np.isfinite(action))


def test_from_env_on_something_else_names_what_it_got():
    with pytest.raises(ValueError, match="not a vfl_env environment"):
        ObserverLinearPolicy.from_env(gym.make("CartPole-v1"))
