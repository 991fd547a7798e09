import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from vfl_env import EndReason, formation_v1, parallel_env


@pytest.mark.filterwarnings("ignore:reset option")
@pytest.mark.parametrize("formation", ["chain", "wedge", [-1, 0, 0]])
def test_parallel_api(formation):
    parallel_api_test(formation_v1.parallel_env(n_followers=3, formation=formation), num_cycles=200)


@pytest.mark.filterwarnings("ignore:reset option")
def test_aec_api():
    api_test(formation_v1.env(n_followers=3, noise_std=1.0), num_cycles=200)


def test_parallel_seed():
    parallel_seed_test(lambda: formation_v1.parallel_env(n_followers=3, maneuver="random", noise_std=1.0))


def test_alias():
    assert parallel_env is formation_v1.parallel_env


def test_each_follower_sees_its_own_parent():
    env = formation_v1.parallel_env(n_followers=3, formation="chain")
    obs, infos = env.reset(seed=0)
    for i, agent in enumerate(env.agents):
        parent = infos[f"follower_{i - 1}"]["follower_pose"] if i else infos[agent]["leader_pose"]
        assert np.allclose(infos[agent]["leader_pose"], parent)
        assert np.allclose(obs[agent][:3], infos[agent]["relative_state"], atol=1e-6)


def test_a_lost_follower_takes_its_subtree_with_it():
    env = formation_v1.parallel_env(n_followers=3, formation="chain")
    env.reset(seed=0, options={"relative_state": [(1.5, 1.0, 0.0), (0.6, 0.0, 0.0), (1.5, 1.0, 0.0)]})
    hold = np.array([0.5, 0.0], np.float32)
    for _ in range(20):
        actions = {a: hold for a in env.agents}
        if "follower_1" in actions:
            actions["follower_1"] = np.array([1.0, 0.0], np.float32)  # drive into follower_0
        _, _, term, trunc, infos = env.step(actions)
        if term.get("follower_1"):
            break
    assert term["follower_1"] and infos["follower_1"]["end_reason"] == EndReason.COLLISION
    assert term["follower_2"] and infos["follower_2"]["end_reason"] == EndReason.PARENT_LOST
    assert not term["follower_0"]
    assert env.agents == ["follower_0"]


def test_max_cycles_truncates():
    env = formation_v1.parallel_env(n_followers=2, max_cycles=5, maneuver="straight")
    env.reset(seed=0, options={"relative_state": (1.5, 1.0, 0.0)})
    for _ in range(5):
        _, _, term, trunc, _ = env.step({a: np.array([0.5, 0.0], np.float32) for a in env.agents})
    assert all(trunc.values()) and env.agents == []


def test_bad_input():
    with pytest.raises(ValueError, match="n_followers"):
        formation_v1.parallel_env(n_followers=0)
    with pytest.raises(ValueError, match="cycle"):
        formation_v1.parallel_env(n_followers=2, formation=[1, 0])
    env = formation_v1.parallel_env(n_followers=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="follower_0"):
        env.step({"follower_0": np.array([np.nan, 0.0]), "follower_1": np.zeros(2)})


def test_every_live_agent_needs_an_action():
    env = formation_v1.parallel_env(n_followers=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing.*follower_1"):
        env.step({"follower_0": np.zeros(2, np.float32)})


def test_a_4000_follower_chain_builds_steps_and_ends_together():
    n = 4000
    env = formation_v1.parallel_env(n_followers=n, formation="chain", desired=(1.5, 1.0), r_max=3.0)
    obs, _ = env.reset(seed=0, options={"relative_state": (1.5, 1.0, 0.0)})
    assert len(obs) == n
    hold = np.array([0.5, 0.0], np.float32)
    _, _, term, trunc, _ = env.step({a: hold for a in env.agents})
    assert len(env.agents) == n and not any(term.values())
    actions = {a: hold for a in env.agents}
    actions["follower_0"] = np.array([-1.0, 0.0], np.float32)  # back away until the leader is lost
    for _ in range(100):
        _, _, term, _, infos = env.step(actions)
        if term["follower_0"]:
            break
    assert infos["follower_0"]["end_reason"] == EndReason.LOST_SIGHT
    assert all(infos[f"follower_{i}"]["end_reason"] == EndReason.PARENT_LOST for i in range(1, n))
    assert all(term.values()) and env.agents == []
