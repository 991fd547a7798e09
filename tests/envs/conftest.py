import gymnasium as gym
import pytest

import vfl_env  # noqa: F401  (registers the ids)

ENV_ID = "vfl_env/FollowTheLeader-v1"


@pytest.fixture
def make_env():
    def _make(**kwargs):
        return gym.make(ENV_ID, **kwargs)

    return _make
