"""Shared pieces of the client tests: the env ids (one place, so a version bump is one line) and a
policy that keeps a follower in its slot for as long as an episode lasts.

Each test module does what a user of one client does (TorchRL, BenchMARL, RL Zoo, SB3, SuperSuit,
Gymnasium's vector wrappers) and skips with a reason when that client is not installed
(``make test-clients`` installs them all in ``.venv-clients``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import vfl_env

#: the registered single-follower id and the PettingZoo module of the formation env
ENV_ID = "vfl_env/FollowTheLeader-v1"
FORMATION = vfl_env.formation_v1

#: a config in which :func:`hold_action` keeps the follower in its slot indefinitely: a straight
#: leader whose command the follower sees, started exactly at the slot with the leader's heading
HOLD_CONFIG = {"maneuver": "straight", "leader_velocity": "known", "sensing": "pose"}
HOLD_START = {"relative_state": (1.5, 1.0, 0.0)}


@pytest.fixture
def env_id() -> str:
    return ENV_ID


@pytest.fixture
def formation():
    return FORMATION


def hold_action(obs: np.ndarray) -> np.ndarray:
    """Drive with the leader's own command (same heading, so the relative pose stays fixed)."""
    config = vfl_env.make_config(**HOLD_CONFIG)
    names = vfl_env.sim.observation_names(config)
    idx = [names.index("v_leader"), names.index("w_leader")]
    return vfl_env.velocity_to_action(np.asarray(obs)[..., idx], config.v_max, config.w_max)


@pytest.fixture
def hold():
    return hold_action


def default_horizon() -> int:
    """The config's default episode length in steps (what a silent cut would stop at)."""
    return vfl_env.make_config(**HOLD_CONFIG).horizon


@pytest.fixture
def make_single():
    def _make(**kwargs):
        return gym.make(ENV_ID, **kwargs)

    return _make
