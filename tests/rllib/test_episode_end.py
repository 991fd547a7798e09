"""The PettingZoo wrapper ends an episode when no follower is left, however the last ones ended."""

from __future__ import annotations

import pytest

pytest.importorskip("ray.rllib", reason="Ray RLlib is not installed (the rllib extra: make test-rllib)")

from agents.rllib.env import FormationPettingZooEnv, env_config, make_pettingzoo_env  # noqa: E402
from vfl_env import formation_v0  # noqa: E402


def test_collision_in_the_truncation_step_ends_the_episode():
    env = formation_v0.parallel_env(n_followers=2, formation="wedge", max_cycles=1)
    wrapped = FormationPettingZooEnv(env)
    z, r_min = env.config.zeta, env.config.r_min
    # follower_0 starts just behind the leader and drives at it at full speed: it collides in step 1,
    # the step in which follower_1 reaches max_cycles=1
    start = [[1.02 * r_min * z, 0.0, 0.0], [1.5 * z, 1.0 * z, 0.0]]
    wrapped.reset(seed=0, options={"relative_state": start})
    _, _, term, trunc, _ = wrapped.step({"follower_0": [1.0, 0.0], "follower_1": [0.0, 0.0]})
    assert term["follower_0"] and not term["follower_1"] and trunc["follower_1"]
    assert term["__all__"] and not trunc["__all__"]  # the stock wrapper sets neither here
    assert not env.agents


def test_the_creator_builds_a_training_group_env():
    env = make_pettingzoo_env(env_config(n_followers=3, formation="chain", sensing="pose",
                                         leader_velocity="hidden"))
    obs, _ = env.reset(seed=0)
    assert sorted(obs) == ["follower_0", "follower_1", "follower_2"]
    assert type(env.par_env.config.maneuver).__name__ == "RandomManeuver"
