"""Gymnasium as a user drives it: ``gym.make`` / ``make_vec`` in every mode with ``max_episode_steps``,
and the vector ``RecordVideo`` wrapper with its defaults."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import vfl_env
from tests.clients.conftest import ENV_ID, FORMATION, HOLD_CONFIG, HOLD_START, default_horizon, hold_action

#: longer than the config's default horizon, so a silent cut at the default shows
LONG = default_horizon() + 25


def _run_single(env, limit: int) -> tuple[int, dict]:
    obs, _ = env.reset(seed=0, options=HOLD_START)
    for t in range(1, limit + 1):
        obs, _, terminated, truncated, info = env.step(hold_action(obs))
        if terminated or truncated:
            assert not terminated, f"the follower was lost at step {t}: {info}"
            return t, info
    return limit + 1, info


def test_gym_make_max_episode_steps_is_the_episode_length():
    env = gym.make(ENV_ID, max_episode_steps=LONG, **HOLD_CONFIG)
    steps, info = _run_single(env, LONG + 10)
    assert steps == LONG
    assert info["end_reason"] == vfl_env.EndReason.TIME_LIMIT
    assert env.unwrapped.config.horizon == LONG


def test_max_steps_and_max_episode_steps_that_disagree_are_refused():
    with pytest.raises(ValueError, match="max_episode_steps"):
        gym.make(ENV_ID, max_steps=100, max_episode_steps=200).reset(seed=0)


@pytest.mark.parametrize("mode", ["sync", "async", "vector_entry_point"])
def test_make_vec_gives_the_same_episode_length_in_every_mode(mode):
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, max_episode_steps=LONG, **HOLD_CONFIG)
    try:
        obs, _ = venv.reset(seed=0, options=HOLD_START)
        ended = None
        for t in range(1, LONG + 11):
            obs, _, terminated, truncated, info = venv.step(hold_action(obs))
            assert not terminated.any(), f"{mode}: lost at step {t}"
            if truncated.any():
                ended = t
                break
        assert ended == LONG, f"{mode}: the episode ended at step {ended}, not at max_episode_steps={LONG}"
        assert truncated.all()
        reasons = info["final_info"]["end_reason"] if "final_info" in info else info["end_reason"]
        assert np.all(np.asarray(reasons) == vfl_env.EndReason.TIME_LIMIT)
    finally:
        venv.close()


def test_pettingzoo_max_cycles_is_the_config_horizon():
    env = FORMATION.parallel_env(n_followers=2, formation="chain", max_cycles=LONG, **HOLD_CONFIG)
    assert env.unwrapped.config.horizon == env.max_cycles == LONG
    obs, _ = env.reset(seed=0, options={"relative_state": [HOLD_START["relative_state"]] * 2})
    for t in range(1, LONG + 11):
        obs, _, terms, truncs, infos = env.step({a: hold_action(o) for a, o in obs.items()})
        assert not any(terms.values()), f"lost at step {t}: {infos}"
        if any(truncs.values()):
            break
    assert t == LONG and all(truncs.values())


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync"])
def test_vector_record_video_with_its_defaults(tmp_path, mode):
    pytest.importorskip("moviepy", reason="RecordVideo writes with moviepy: pip install moviepy")
    from gymnasium.wrappers.vector import RecordVideo

    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, render_mode="rgb_array",
                        max_episode_steps=8)
    venv = RecordVideo(venv, str(tmp_path))
    venv.reset(seed=0)
    for _ in range(10):
        venv.step(venv.action_space.sample())
    venv.close()
    videos = sorted(p.name for p in tmp_path.glob("*.mp4"))
    assert videos, f"no video written in {mode} mode"


def test_vector_entry_point_reads_its_own_keywords_as_plain_kwargs():
    """``vector_entry_point`` refuses ``vector_kwargs``: the vector env's own keywords are plain ones."""
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP, render_env_index=None,
                        render_mode="rgb_array")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 3 and all(f.dtype == np.uint8 and f.ndim == 3 for f in frames)
    venv.close()


def test_setting_max_cycles_as_parallel_api_test_does_moves_the_horizon():
    env = FORMATION.parallel_env(n_followers=2, **HOLD_CONFIG)
    env.max_cycles = 7
    assert env.unwrapped.config.horizon == 7
    obs, _ = env.reset(seed=0, options={"relative_state": [HOLD_START["relative_state"]] * 2})
    ended = None
    for t in range(1, 20):
        obs, _, terms, truncs, _ = env.step({a: hold_action(o) for a, o in obs.items()})
        if any(truncs.values()) or any(terms.values()):
            ended = t
            break
    assert ended == 7 and all(truncs.values())


@pytest.mark.parametrize("make", [
    lambda: gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_steps=50,
                         max_episode_steps=60),
    lambda: FORMATION.parallel_env(n_followers=2, max_steps=50, max_cycles=60),
    lambda: vfl_env.FormationVectorEnv(num_envs=2, max_cycles=50, max_episode_steps=60),
])
def test_episode_lengths_that_disagree_are_refused_in_every_path(make):
    with pytest.raises(ValueError, match="disagree"):
        make()
