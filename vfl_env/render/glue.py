"""What the envs' ``render()`` / ``close()`` call (one implementation for every env kind)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from vfl_env.render.frame import Renderer

__all__ = ["configure", "render_env", "close_env", "agent_index"]


def configure(env: Any, width: int = 640, height: int = 480, **options: Any) -> Renderer:
    """Give ``env`` (any env kind, or a wrapper of one) a renderer of ``width`` x ``height`` pixels
    before it renders; ``options`` as :class:`Renderer` (``trail_seconds``, ``supersample``, ``fps``,
    ``caption``).
    Returns the renderer (its ``view`` and ``inset_view`` map to the pixels of the last frame)."""
    env = getattr(env, "unwrapped", env)
    close_env(env)
    env._renderer = Renderer(env.config, width, height, **options)
    return env._renderer


def _renderer(env: Any) -> Renderer:
    if getattr(env, "_renderer", None) is None:
        env._renderer = Renderer(env.config)
    return env._renderer


def render_env(env: Any, env_index: int | None = 0, agent: int = 0):
    """Render ``env`` (an object with ``config``, ``world`` and ``render_mode``) in its render mode.

    ``"rgb_array"``: the frame of env ``env_index`` of the world, ``(480, 640, 3)`` uint8, or a tuple
    of every env's frame for ``env_index=None``.  ``"human"``: that frame is shown in a pygame window
    (env 0 for ``env_index=None``) and ``None`` is returned.  Without a render mode Gymnasium's
    warning is logged and ``None`` returned.
    """
    mode = env.render_mode
    if mode is None:
        gym.logger.warn(
            "You are calling render() without a render mode; create the env with "
            'render_mode="rgb_array" or render_mode="human".'
        )
        return None
    renderer = _renderer(env)
    if env_index is None:
        frames = tuple(renderer.render(env.world, b, agent) for b in range(env.world.batch))
        if mode == "rgb_array":
            return frames
        frame = frames[0]
    else:
        frame = renderer.render(env.world, int(env_index), agent)
    if mode == "human":
        renderer.show(frame)
        return None
    return frame


def close_env(env: Any) -> None:
    """Close ``env``'s renderer (and its window), if it has one."""
    renderer = getattr(env, "_renderer", None)
    if renderer is not None:
        renderer.close()
        env._renderer = None


def agent_index(env: Any, agent: int | str) -> int:
    """A follower index from an index or an agent name ``"follower_i"``."""
    if isinstance(agent, str):
        names = list(getattr(env, "possible_agents", []))
        if agent not in names:
            raise ValueError(f"render_agent must be one of {names} or an index, got {agent!r}")
        return names.index(agent)
    if isinstance(agent, bool) or not isinstance(agent, (int, np.integer)):
        raise ValueError(f"render_agent must be an agent name or an index, got {agent!r}")
    return int(agent)
