"""Stable-Baselines3 as in any SB3 project: ``PPO.load`` + ``evaluate_policy`` on
``make_vec_env(id, wrapper_class=HistoryObservation)``, and the checkers."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from tests.clients.conftest import ENV_ID

pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is not installed (pip install .[train])")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

from agents.policies.wrappers import HistoryObservation  # noqa: E402

PRETRAINED = Path(__file__).resolve().parents[2] / "agents" / "pretrained"
EVAL = {"sensing": "pose", "maneuver": "paper", "dt": 0.05, "max_steps": 200}


def _episode_returns(model, venv, n: int) -> list[float]:
    returns, _ = evaluate_policy(model, venv, n_eval_episodes=n, deterministic=True,
                                 return_episode_rewards=True)
    return sorted(returns)


def policy_input(env):
    """The shipped follower's input, as its model card writes it: the wrappers its ``vfl_meta`` names."""
    meta = PPO.load(str(PRETRAINED / "model.zip"), device="cpu").vfl_meta
    if meta.get("features") is not None:
        from agents.policies.wrappers import FeatureObservation

        env = FeatureObservation(env, features=meta["features"])
    return HistoryObservation(env, length=meta["history"])


def test_ppo_load_and_evaluate_policy_with_the_public_wrapper():
    venv = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs=EVAL, wrapper_class=policy_input)
    venv = VecNormalize.load(str(PRETRAINED / "vecnormalize.pkl"), venv)
    venv.training, venv.norm_reward = False, False
    model = PPO.load(str(PRETRAINED / "model.zip"), device="cpu")
    returns = _episode_returns(model, venv, 2)

    # the project's own loader (history inside the policy) on the same envs and seeds scores the same
    from agents.policies.sb3 import SB3Policy

    raw = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs=EVAL)
    assert returns == pytest.approx(_episode_returns(SB3Policy.load(PRETRAINED), raw, 2), rel=1e-5)
    # and it follows: the 200-step episodes end by the time limit with most of the reward earned
    assert min(returns) > 100


def test_history_observation_matches_vec_history():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.policies.history import VecHistory

    wrapped = DummyVecEnv([lambda: HistoryObservation(gym.make(ENV_ID, **EVAL), length=3)])
    vec = VecHistory(DummyVecEnv([lambda: gym.make(ENV_ID, **EVAL)]), length=3)
    wrapped.seed(7)
    vec.seed(7)
    a, b = wrapped.reset(), vec.reset()
    rng = np.random.default_rng(0)
    for _ in range(40):
        np.testing.assert_array_equal(a, b)
        action = rng.uniform(-1.5, 1.5, size=(1, 2)).astype(np.float32)
        a, _, done_a, _ = wrapped.step(action)
        b, _, done_b, _ = vec.step(action)
        np.testing.assert_array_equal(done_a, done_b)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(gym.make(ENV_ID).unwrapped)
    check_env(HistoryObservation(gym.make(ENV_ID), length=2))
