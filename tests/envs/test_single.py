import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from vfl_env import EndReason, FollowTheLeaderEnv, action_to_velocity, velocity_to_action

CONFIGS = [
    {},
    {"sensing": "position"},
    {"sensing": "panoramic", "leader_velocity": "known", "noise_std": 2.0, "dropout": 0.2},
    {"maneuver": "random", "xi": 0.0, "zeta": 0.5, "noise_std": 1.0},
    {"latency_steps": 2, "latency_jitter": 1, "actuator_tau": (0.1, 0.05), "accel_max": 3.0, "slip_std": 0.05,
     "calibration_error": 0.1, "noise_std": 1.0},
]


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_gymnasium_check_env_without_warnings(make_env, kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(make_env(**kwargs).unwrapped)


@pytest.mark.parametrize("kwargs", CONFIGS)
def test_sb3_check_env_without_warnings(kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(FollowTheLeaderEnv(**kwargs))


def test_observation_layout_and_info(make_env):
    env = make_env(leader_velocity="known")
    obs, info = env.reset(seed=0)
    names = ("p1", "p2", "phi", "v_leader", "w_leader", "p1_star", "p2_star")
    assert env.unwrapped.observation_names == names
    assert obs.dtype == np.float32 and obs in env.observation_space
    # noise-free: the measurement is the exact relative state (zeta = 1)
    assert np.allclose(obs[:3], info["relative_state"], atol=1e-6)
    assert np.allclose(obs[3:5], [1.0, 0.0]) and np.allclose(obs[5:], [1.5, 1.0])
    obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    for key in ("leader_pose", "follower_pose", "leader_velocity", "follower_velocity",
                "relative_state", "formation_error", "visible"):
        assert key in info
    assert np.allclose(info["follower_velocity"], [1.0, 0.0])
    assert np.allclose(info["leader_velocity"], [1.0, 0.0])
    e = np.linalg.norm(info["relative_state"][:2] - [1.5, 1.0])
    assert info["formation_error"] == pytest.approx(e)
    assert reward == pytest.approx(np.exp(-e / 0.25) - 0.01 * 0.25)


def test_a_batch_of_one_action_is_accepted(make_env):
    env = make_env()
    env.reset(seed=0)
    *_, info = env.step(np.array([[0.5, 0.0]], dtype=np.float32))  # what SB3's predict returns
    assert np.allclose(info["follower_velocity"], [1.0, 0.0])


def test_action_mapping_round_trip_and_saturation():
    u = action_to_velocity(np.array([0.5, -0.25]), 2.0, 4.0)
    assert np.allclose(u, [1.0, -1.0])
    assert np.allclose(velocity_to_action(u, 2.0, 4.0), [0.5, -0.25])
    assert np.allclose(action_to_velocity(np.array([3.0, -7.0]), 2.0, 4.0), [2.0, -4.0])


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [1.0, 0.0, 0.0], "fast", [[[0.1, 0.2]]]])
def test_bad_actions_raise(make_env, bad):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(bad)


def test_reset_options_choose_the_start(make_env):
    env = make_env()
    _, info = env.reset(seed=0, options={"relative_state": (2.0, -0.5, 0.3), "leader_pose": (1, 2, 0.5)})
    assert np.allclose(info["relative_state"], [2.0, -0.5, 0.3])
    assert np.allclose(info["leader_pose"], [1, 2, 0.5])
    with pytest.raises(ValueError, match="relative_state"):
        env.reset(options={"relative_state": (0.1, 0.0, 0.0)})
    with pytest.raises(ValueError, match="relative_state"):
        env.reset(options={"relative_state": (1.0, 0.0)})


def test_collision_terminates(make_env):
    env = make_env()
    env.reset(seed=0, options={"relative_state": (0.6, 0.0, 0.0)})
    for _ in range(20):
        *_, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and not truncated and info["end_reason"] == EndReason.COLLISION


def test_loss_of_sight_terminates(make_env):
    env = make_env()
    env.reset(seed=0, options={"relative_state": (3.5, 0.0, 0.0)})
    for _ in range(40):
        *_, terminated, truncated, info = env.step(np.array([-1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["end_reason"] == EndReason.LOST_SIGHT


def test_long_episode_is_not_cut_by_a_registered_time_limit(make_env):
    env = make_env(maneuver="straight", max_steps=3000, dt=0.01)
    env.reset(seed=0, options={"relative_state": (1.5, 1.0, 0.0)})
    steps, truncated = 0, False
    hold = velocity_to_action(np.array([1.0, 0.0]), 2.0, 2.0)
    while not truncated:
        _, _, terminated, truncated, _ = env.step(hold)
        steps += 1
        assert not terminated
    assert steps == 3000


def test_default_horizon_is_30_seconds(make_env):
    assert make_env(dt=0.05).unwrapped.config.horizon == 600


def test_same_seed_same_episode(make_env):
    def run(seed):
        env = make_env(maneuver="random", noise_std=1.0, dropout=0.1)
        out = [env.reset(seed=seed)[0]]
        for _ in range(30):
            out.append(env.step(np.array([0.5, 0.1], dtype=np.float32))[0])
        return np.stack(out)

    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_bad_config_is_refused_by_gym_make():
    with pytest.raises(ValueError, match="xi"):
        gym.make("vfl_env/FollowTheLeader-v1", xi=2.0)
    with pytest.raises(ValueError, match="n_followers"):
        gym.make("vfl_env/FollowTheLeader-v1", n_followers=3)


def test_config_is_exposed(make_env):
    env = make_env(noise_std=0.5)
    assert env.unwrapped.config.noise_std == 0.5


def test_fresh_observation_arrays(make_env):
    env = make_env()
    a, _ = env.reset(seed=0)
    b, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert a is not b and not np.shares_memory(a, b)


def test_seed_none_continues_the_stream_and_an_unseeded_env_is_random():
    a, b = FollowTheLeaderEnv(), FollowTheLeaderEnv()
    first = [a.reset(seed=3)[0], a.reset()[0], a.reset()[0]]
    again = [b.reset(seed=3)[0], b.reset()[0], b.reset()[0]]
    assert all(np.array_equal(x, y) for x, y in zip(first, again))  # episodes 0, 1, 2 of seed 3
    assert not np.array_equal(first[0], first[1]) and not np.array_equal(first[1], first[2])
    assert not np.array_equal(FollowTheLeaderEnv().reset()[0], FollowTheLeaderEnv().reset()[0])


def test_info_holds_fresh_numbers_and_arrays_only():
    env = FollowTheLeaderEnv(noise_std=1.0)
    _, info0 = env.reset(seed=0)
    _, _, _, _, info1 = env.step(np.zeros(2, np.float32))
    truth = env.world.truth
    for info in (info0, info1):
        assert type(info["end_reason"]) is int and type(info["visible"]) is bool
        assert type(info["formation_error"]) is float
        for key in ("leader_pose", "follower_pose", "relative_state", "leader_velocity", "follower_velocity"):
            assert isinstance(info[key], np.ndarray) and not np.shares_memory(info[key], truth)
    assert not np.shares_memory(info0["relative_state"], info1["relative_state"])
