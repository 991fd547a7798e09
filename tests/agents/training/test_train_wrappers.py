"""The single-follower training env and wrappers: scenario groups and re-draws, the action-rate
penalty, the slot-error features (known answers)."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecMonitor

from agents.benchmark.distribution import is_held_out_slot
from agents.policies.features import VecFeatures, add_features, feature_names
from agents.training.scenario_env import ScenarioVecEnv
from agents.training.shaping import VecRewardShaping, action_rate_penalty
from agents.training.vec import VectorEnvAdapter
from vfl_env import FollowTheLeaderVectorEnv

NAMES = ("p1", "p2", "phi", "p1_star", "p2_star")


def test_action_rate_penalty_known_answers():
    prev = np.array([[0.0, 0.0], [0.5, -0.5], [0.0, 0.0]])
    act = np.array([[0.1, 0.2], [0.5, -0.5], [3.0, 0.0]])  # the last is clipped to 1
    dt = np.array([0.05, 0.04, 0.1])
    got = action_rate_penalty(prev, act, dt, 0.01, np.array([False, False, False]))
    np.testing.assert_allclose(got, [0.01 * (2.0**2 + 4.0**2), 0.0, 0.01 * 10.0**2])
    got = action_rate_penalty(prev, act, dt, 0.01, np.array([True, False, False]))
    assert got[0] == 0.0  # no previous action at an episode's start


def test_penalty_wrapper_subtracts_exactly_the_formula_with_each_envs_dt():
    envs = [FollowTheLeaderVectorEnv(num_envs=1, autoreset_mode=AutoresetMode.SAME_STEP, dt=dt, max_steps=3)
            for dt in (0.05, 0.04)]
    plain = VectorEnvAdapter([FollowTheLeaderVectorEnv(num_envs=1, autoreset_mode=AutoresetMode.SAME_STEP,
                                                       dt=dt, max_steps=3) for dt in (0.05, 0.04)])
    venv = VecRewardShaping(VecMonitor(VectorEnvAdapter(envs)), action_rate_weight=0.02)
    venv.seed(3)
    plain.seed(3)
    venv.reset()
    plain.reset()
    np.testing.assert_allclose(venv.dt, [0.05, 0.04])
    actions = [np.array([[0.5, 0.1], [0.5, 0.1]]), np.array([[0.6, -0.1], [0.4, 0.3]]),
               np.array([[0.6, -0.1], [0.2, 0.3]]), np.array([[0.0, 0.0], [0.9, 0.9]])]
    prev = None
    for k, a in enumerate(actions):
        venv.step_async(a)
        _, r, done, _ = venv.step_wait()
        plain.step_async(a)
        _, r0, _, _ = plain.step_wait()
        expected = (np.zeros(2) if prev is None
                    else 0.02 * np.sum(((a - prev) / venv.dt[:, None]) ** 2, axis=1))
        np.testing.assert_allclose(r0 - r, expected, rtol=1e-5, atol=1e-6)
        prev = a
        if k == 2:  # max_steps=3: both episodes end; the next step is a first step again
            assert done.all()
            prev = None


def test_slot_error_features_known_answers():
    obs = np.array([[1.5, 1.0, 0.0, 1.5, 1.0],      # at the slot
                    [2.0, 0.0, 0.1, 1.0, 0.0],      # straight ahead, 1 too far
                    [-1.0, 0.0, 0.0, -1.0, 1e-9],   # bearing error wraps around +-pi
                    [0.0, 1.0, 0.0, 1.0, 0.0]])     # 90 degrees left of the slot, same range
    f = add_features(obs, NAMES, "slot_error")
    assert feature_names(NAMES, "slot_error")[-4:] == ("e1", "e2", "e_sep", "e_bearing")
    np.testing.assert_allclose(f[:, :5], obs.astype(np.float32))
    np.testing.assert_allclose(f[0, 5:], [0, 0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(f[1, 5:], [1, 0, 1, 0], atol=1e-6)
    assert abs(f[2, 8]) < 1e-6
    np.testing.assert_allclose(f[3, 5:], [-1, 1, 0, np.pi / 2], atol=1e-6)
    assert add_features(obs, NAMES, None).shape == (4, 5)
    with pytest.raises(ValueError, match="features"):
        add_features(obs, NAMES, "polar")
    with pytest.raises(ValueError, match="p1_star"):
        add_features(obs[:, :4], ("u_axle", "v_axle", "u_front", "v_front"), "slot_error")


def test_feature_wrapper_extends_observations_and_terminal_observations():
    raw = VectorEnvAdapter(FollowTheLeaderVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP,
                                                    max_steps=2))
    venv = VecFeatures(raw, NAMES)
    assert venv.observation_space.shape == (9,)
    venv.seed(0)
    obs = venv.reset()
    np.testing.assert_allclose(obs[:, 5:7], obs[:, :2] - obs[:, 3:5], atol=1e-6)
    for _ in range(2):
        venv.step_async(np.zeros((2, 2), dtype=np.float32))
        obs, _, done, infos = venv.step_wait()
    assert done.all() and all(info["terminal_observation"].shape == (9,) for info in infos)


def test_scenario_env_groups_redraws_and_seeding():
    a = ScenarioVecEnv(groups=3, envs_per_group=2, seed=5)
    b = ScenarioVecEnv(groups=3, envs_per_group=2, seed=5)
    assert a.num_envs == 6 and [e.num_envs for e in a.envs] == [2, 2, 2]
    assert not any(is_held_out_slot(s.desired) for s in a.scenarios)
    slots = [e.config.slots[0].tolist() for e in a.envs]
    assert slots == [list(s.desired) for s in a.scenarios] and len({tuple(s) for s in slots}) == 3
    for env in (a, b):
        env.seed(11)
    np.testing.assert_array_equal(a.reset(), b.reset())
    first = [s.desired for s in a.scenarios]
    a.redraw()
    b.redraw()
    assert [s.desired for s in a.scenarios] != first and a.draw == 1
    np.testing.assert_array_equal(a.reset(), b.reset())  # re-draws are seeded too
    obs = a.reset()
    np.testing.assert_allclose(obs[:, 3:5], np.repeat([s.desired for s in a.scenarios], 2, axis=0), rtol=1e-6)
    with pytest.raises(ValueError, match="groups"):
        ScenarioVecEnv(groups=0, envs_per_group=2)


def test_failure_penalty_only_on_terminations_not_on_the_time_limit():
    def venv(r_max):
        env = FollowTheLeaderVectorEnv(num_envs=1, autoreset_mode=AutoresetMode.SAME_STEP, max_steps=5,
                                       r_max=r_max)
        return VectorEnvAdapter(env)

    for r_max, expect_fail in ((2.3, True), (4.0, False)):
        plain, shaped = venv(r_max), VecRewardShaping(venv(r_max), failure_penalty=7.0)
        for v in (plain, shaped):
            v.seed(0)
            v.reset()
        for _ in range(5):  # full reverse: out of sight within 5 steps only with the small r_max
            a = np.array([[-1.0, 0.0]], dtype=np.float32)
            plain.step_async(a)
            _, r0, d0, infos = plain.step_wait()
            shaped.step_async(a)
            _, r, _, _ = shaped.step_wait()
            failed = d0[0] and not infos[0]["TimeLimit.truncated"]
            assert r0[0] - r[0] == pytest.approx(7.0 if failed else 0.0, abs=1e-5)
            if d0[0]:
                assert failed == expect_fail
                break
        else:
            raise AssertionError("the episode did not end")
