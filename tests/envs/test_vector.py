import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from vfl_env import FollowTheLeaderVectorEnv

ENV_ID = "vfl_env/FollowTheLeader-v1"

KW = {"maneuver": "random", "noise_std": 1.5, "dropout": 0.1, "max_steps": 40,
      "start_spread": (0.8, 0.8, 1.0)}


def _singles(n, seed):
    envs = [gym.make(ENV_ID, **KW) for _ in range(n)]
    obs = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(envs)])
    return envs, obs


def test_make_vec_gives_the_batched_class():
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", **KW)
    assert isinstance(venv.unwrapped, FollowTheLeaderVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.observation_space.shape == (3, 5)


def test_next_step_equals_single_envs_step_for_step():
    n = 4
    venv = FollowTheLeaderVectorEnv(num_envs=n, **KW)
    obs, _ = venv.reset(seed=10)
    envs, single = _singles(n, 10)
    assert np.array_equal(obs, single)
    rng = np.random.default_rng(0)
    done = np.zeros(n, bool)
    resets = 0
    for _ in range(150):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(act)
        for i, e in enumerate(envs):
            if done[i]:
                o, _ = e.reset()
                r, term_i, trunc_i = 0.0, False, False
                resets += 1
            else:
                o, r, term_i, trunc_i, inf = e.step(act[i])
                assert np.array_equal(inf["follower_pose"], info["follower_pose"][i])
            assert np.array_equal(o, obs[i]) and r == rew[i] and term_i == term[i] and trunc_i == trunc[i]
            done[i] = term_i or trunc_i
    assert resets >= n  # every env went through at least one autoreset


def test_same_step_autoreset_matches_and_reports_final_obs():
    n = 3
    venv = FollowTheLeaderVectorEnv(num_envs=n, autoreset_mode=AutoresetMode.SAME_STEP, **KW)
    obs, _ = venv.reset(seed=5)
    envs, single = _singles(n, 5)
    rng = np.random.default_rng(1)
    finals = 0
    for _ in range(100):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(act)
        for i, e in enumerate(envs):
            o, r, term_i, trunc_i, inf = e.step(act[i])
            assert r == rew[i] and term_i == term[i] and trunc_i == trunc[i]
            if term_i or trunc_i:
                finals += 1
                assert info["_final_obs"][i]
                assert np.array_equal(info["final_obs"][i], o)
                assert np.array_equal(info["final_info"]["relative_state"][i], inf["relative_state"])
                o, _ = e.reset()
            assert np.array_equal(o, obs[i])
    assert finals >= n


def test_reset_mask_resets_only_masked_envs():
    venv = FollowTheLeaderVectorEnv(num_envs=3, **KW)
    obs, _ = venv.reset(seed=0)
    stepped, *_ = venv.step(np.zeros((3, 2), np.float32))
    again, _ = venv.reset(options={"reset_mask": np.array([True, False, False])})
    assert not np.array_equal(again[0], stepped[0])
    assert np.array_equal(again[1:], stepped[1:])


def test_bad_vector_input():
    with pytest.raises(ValueError, match="num_envs"):
        FollowTheLeaderVectorEnv(num_envs=0)
    venv = FollowTheLeaderVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="actions"):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
