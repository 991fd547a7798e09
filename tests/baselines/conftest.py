"""Shared helpers for the baseline tests: the paper's Sec. V run."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vfl_env  # noqa: F401  (registers the ids)

ENV_ID = "vfl_env/FollowTheLeader-v1"
SLOT = (1.5, 1.0)
START = (2.0, 0.5, 0.2)


def sec_v_env(dt: float = 0.01, seconds: float = 30.0, **config) -> gym.Env:
    """The paper maneuver, noise-free, ``seconds`` long at ``dt``."""
    return gym.make(ENV_ID, maneuver="paper", dt=dt, max_steps=round(seconds / dt), desired=SLOT,
                    **config)


def rollout(env: gym.Env, policy, start=START, seed: int = 0) -> dict[str, np.ndarray]:
    """One episode from ``reset(options={"relative_state": start})``; per-step arrays."""
    obs, info = env.reset(seed=seed, options={"relative_state": start})
    state, errors, rel, vel, end = None, [info["formation_error"]], [info["relative_state"]], [], 0
    while True:
        action, state = policy.predict(obs, state)
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(info["formation_error"])
        rel.append(info["relative_state"])
        vel.append(info["follower_velocity"])
        if terminated or truncated:
            end = info["end_reason"]
            break
    dt = env.unwrapped.config.dt
    return {"t": np.arange(len(errors)) * dt, "error": np.array(errors), "rel": np.array(rel),
            "velocity": np.array(vel), "end_reason": end, "state": state}


@pytest.fixture
def make_sec_v_env():
    return sec_v_env


@pytest.fixture(name="rollout")
def rollout_fixture():
    return rollout
