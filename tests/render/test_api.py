"""Render API of every env kind: Gymnasium's and PettingZoo's own checks, frame types, modes."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import render_test

import vfl_env
from vfl_env import formation_v1
from vfl_env.envs.vector import FollowTheLeaderVectorEnv


def _is_frame(x) -> bool:
    return isinstance(x, np.ndarray) and x.dtype == np.uint8 and x.ndim == 3 and x.shape[2] == 3


def test_check_env_with_render_checks_passes_without_warnings():
    env = gym.make("vfl_env/FollowTheLeader-v1", render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # also makes a "human" env from the spec and renders it
    assert [str(w.message) for w in caught] == []
    env.close()


def test_pettingzoo_render_test_passes():
    render_test(lambda render_mode=None: formation_v1.env(n_followers=3, render_mode=render_mode))


@pytest.mark.parametrize("kind", ["single", "vector", "parallel", "aec"])
def test_every_env_kind_declares_and_renders_both_modes(kind):
    def make(mode):
        if kind == "single":
            return gym.make("vfl_env/FollowTheLeader-v1", render_mode=mode)
        if kind == "vector":
            return gym.make_vec("vfl_env/FollowTheLeader-v1", num_envs=3,
                                vectorization_mode="vector_entry_point", render_mode=mode)
        if kind == "parallel":
            return formation_v1.parallel_env(n_followers=2, render_mode=mode)
        return formation_v1.env(n_followers=2, render_mode=mode)

    for mode in ("rgb_array", "human"):
        env = make(mode)
        assert env.metadata["render_modes"] == ["rgb_array", "human"]
        env.reset(seed=0)
        out = env.render()
        if kind == "vector" and mode == "rgb_array":  # a tuple of every env's frame, as SyncVectorEnv
            assert isinstance(out, tuple) and len(out) == 3
            out = out[0]
        assert _is_frame(out) if mode == "rgb_array" else out is None
        if mode == "rgb_array":
            assert out.shape == (480, 640, 3)
        env.close()


def test_human_mode_opens_a_pygame_window_and_close_closes_it():
    pygame = pytest.importorskip("pygame")
    env = vfl_env.FollowTheLeaderEnv(render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    screen = pygame.display.get_surface()
    assert pygame.display.get_init() and screen.get_size() == (640, 480)
    shown = pygame.surfarray.array3d(screen).swapaxes(0, 1)
    assert np.array_equal(shown, env._renderer.render(env.world))  # the same frame, not transposed
    env.close()
    assert not pygame.display.get_init()


def test_render_without_mode_warns_and_returns_none():
    env = vfl_env.FollowTheLeaderEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert env.render() is None


def test_render_before_reset_still_gives_a_frame():
    assert _is_frame(vfl_env.FollowTheLeaderEnv(render_mode="rgb_array").render())


def test_frames_are_fresh_arrays():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    env.reset(seed=0)
    a, b = env.render(), env.render()
    assert a is not b and not np.shares_memory(a, b) and np.array_equal(a, b)


def test_vector_env_renders_the_chosen_env_or_all():
    kw = dict(num_envs=3, render_mode="rgb_array", maneuver="random")
    env = FollowTheLeaderVectorEnv(render_env_index=0, **kw)
    env.reset(seed=0)
    first = env.render()
    assert _is_frame(first)
    env.render_env_index = 2
    third = env.render()
    assert _is_frame(third) and not np.array_equal(first, third)
    same = FollowTheLeaderVectorEnv(render_env_index=2, **kw)
    same.reset(seed=0)
    assert np.array_equal(same.render(), third)
    same.render_env_index = None
    frames = same.render()
    assert isinstance(frames, tuple) and len(frames) == 3 and all(map(_is_frame, frames))
    assert np.array_equal(frames[0], first) and np.array_equal(frames[2], third)


def test_vector_env_render_works_with_gymnasium_vector_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers.vector import RecordVideo

    env = RecordVideo(FollowTheLeaderVectorEnv(num_envs=2, render_mode="rgb_array"), str(tmp_path))
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


@pytest.mark.parametrize("bad", [3, -1, 1.5, True, "0"])
def test_vector_env_rejects_a_bad_render_env_index(bad):
    with pytest.raises(ValueError, match="render_env_index"):
        FollowTheLeaderVectorEnv(num_envs=3, render_env_index=bad)


def test_formation_render_agent_picks_the_inset_follower():
    env = formation_v1.parallel_env(n_followers=3, render_mode="rgb_array")
    env.reset(seed=0)
    frames = []
    for agent in (0, "follower_2"):
        env.render_agent = agent
        frames.append(env.render())
    assert not np.array_equal(frames[0], frames[1])
    env.render_agent = "follower_9"
    with pytest.raises(ValueError, match="render_agent"):
        env.render()


def test_renderer_is_imported_lazily():
    code = (
        "import sys, numpy as np, vfl_env\n"
        "env = vfl_env.FollowTheLeaderEnv(render_mode='rgb_array'); env.reset(seed=0)\n"
        "env.step(np.zeros(2, np.float32))\n"
        "assert 'vfl_env.render' not in sys.modules\n"
        "env.render(); assert 'vfl_env.render' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_missing_pillow_raises_dependency_not_installed_with_install_hint(monkeypatch):
    for name in [m for m in sys.modules if m == "vfl_env.render" or m.startswith("vfl_env.render.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "PIL", None)  # makes `import PIL` fail
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(gym.error.DependencyNotInstalled, match=r"run pip install pillow"):
        env.render()


@pytest.mark.parametrize("kind", ["single", "vector", "parallel"])
def test_human_mode_draws_every_step_without_a_render_call(kind):
    if kind == "single":
        env = vfl_env.FollowTheLeaderEnv(render_mode="human")
        env.reset(seed=0)
        step = lambda: env.step(np.zeros(2, np.float32))  # noqa: E731
    elif kind == "vector":
        env = FollowTheLeaderVectorEnv(num_envs=2, render_mode="human")
        env.reset(seed=0)
        step = lambda: env.step(np.zeros((2, 2), np.float32))  # noqa: E731
    else:
        env = formation_v1.parallel_env(n_followers=2, render_mode="human")
        env.reset(seed=0)
        step = lambda: env.step({a: np.zeros(2, np.float32) for a in env.agents})  # noqa: E731
    assert env._renderer is not None  # reset drew the first frame
    before = len(env._renderer.trail(0))
    step()
    assert len(env._renderer.trail(0)) > before
    env.close()
