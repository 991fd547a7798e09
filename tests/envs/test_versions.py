"""v1 replaced v0 of both env ids (counter-based starts and noise): the old names say so."""

import gymnasium as gym
import pytest

import vfl_env


def test_the_gymnasium_v0_id_points_to_v1():
    with pytest.warns(DeprecationWarning), pytest.raises(gym.error.DeprecatedEnv, match="FollowTheLeader-v1"):
        gym.make("vfl_env/FollowTheLeader-v0")


def test_formation_v0_points_to_formation_v1():
    with pytest.raises(ImportError, match="formation_v1"):
        from vfl_env import formation_v0  # noqa: F401
    with pytest.raises(AttributeError, match="no attribute"):
        vfl_env.formation_v9  # noqa: B018


def test_the_version_is_in_the_metadata():
    assert vfl_env.formation_v1.parallel_env().metadata["name"] == "formation_v1"
    assert gym.spec("vfl_env/FollowTheLeader-v1").version == 1
