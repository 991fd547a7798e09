"""``FollowTheLeaderVectorEnv``: B single-follower envs stepped as one numpy batch."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from vfl_env.envs.batched import (
    check_autoreset_mode,
    check_batch,
    check_render_env_index,
    reset_rows,
    same_step_finals,
    vector_info,
)
from vfl_env.envs.spaces import action_space, observation_space
from vfl_env.sim.actions import check_action
from vfl_env.sim.config import make_config, with_episode_limit
from vfl_env.sim.validate import check_seeds
from vfl_env.sim.world import NonFiniteActions, World, info_arrays, observation_names


class FollowTheLeaderVectorEnv(VectorEnv):
    """The numpy-batched vector version of :class:`~vfl_env.envs.single.FollowTheLeaderEnv`.

    Made by ``gym.make_vec("vfl_env/FollowTheLeader-v1", num_envs=B,
    vectorization_mode="vector_entry_point", **config)``, or directly.  Every step is one batched
    call of the step kernel through :class:`vfl_env.sim.World`, and resets of the envs that end are
    one vectorised call too (no Python loop over envs): their starts are counter-based draws of
    each env's own stream (seeded ``seed + i`` by ``reset(seed=seed)``, as Gymnasium's
    ``SyncVectorEnv`` does), so the trajectories equal B single envs seeded alike, over autoresets.

    ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default; the step after an episode ends
    resets that env and ignores its action, with reward 0) or ``AutoresetMode.SAME_STEP`` (the
    ending step already returns the new episode's first observation; the last one is in
    ``info["final_obs"]``, its info in ``info["final_info"]``, with ``_final_obs`` masks).
    ``reset(options={"reset_mask": mask})`` resets only the envs in ``mask``; other option keys
    are those of the single env (``relative_state``, ``leader_pose``, ``params``) and apply to every
    env reset, or give one row per env reset (``(R, 1, 3)``, ``(R, 3)``, ``(R, n_params)``, R the
    number of envs reset, in row order): e.g. ``params`` gives each row its own maneuver
    parameters in one env.

    ``info`` holds one array per key (leading axis B) and a ``_key`` mask, as Gymnasium's vector
    envs do; ``end_reason`` holds :class:`vfl_env.EndReason` codes (integers), as in the single env
    (and ``true_camera`` ``(B, 5)`` when ``calibration_error > 0``).  The reality-gap keywords act
    as in the single env, bit for bit.

    ## Version History

    As the single env: v1, counter-based starts and a leaner noise stream, same distributions
    (observations for a given seed differ from v0); v0, initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 20,
                                "autoreset_mode": AutoresetMode.NEXT_STEP}
    _renderer = None  # made by the first render() (vfl_env.render is imported only then)

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        render_env_index: int | None = None,
        **config: Any,
    ):
        self.num_envs = check_batch(num_envs, 1)  # before the batched spaces are allocated
        if config.get("n_followers", 1) != 1:
            raise ValueError(f"n_followers must be 1 for FollowTheLeader-v1, got {config['n_followers']!r}")
        mode = check_autoreset_mode(autoreset_mode)
        self.config = make_config(**with_episode_limit(config, max_episode_steps=max_episode_steps))
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = self.config.render_mode
        self.render_env_index = check_render_env_index(render_env_index, self.num_envs)
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = observation_names(self.config)
        self.world = World(self.config, batch=self.num_envs)
        self._actions = self.world.action[:, 0]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)

    @property
    def unwrapped(self):
        return self

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        seeds = check_seeds(seed, self.num_envs)
        super().reset(seed=seeds[0] if seed is not None and not isinstance(seed, (list, tuple)) else None)
        rows = reset_rows(self.world, self.np_random, seed, options)
        self._needs_reset[rows] = False
        infos = vector_info(info_arrays(self.world, 0))
        if self.render_mode == "human":
            self.render()
        return self.world.obs[:, 0].copy(), infos

    def step(self, actions):
        if (type(actions) is np.ndarray and actions.shape == (self.num_envs, 2)
                and actions.dtype.kind == "f"):
            self._actions[:] = actions
        else:
            self._actions[:] = check_action(actions, (self.num_envs, 2), name="actions")
        world = self.world
        try:
            world.step()
        except NonFiniteActions:  # a maneuver's own error passes through
            raise ValueError(f"actions must be finite (no NaN or inf), got {actions!r}") from None
        restart = np.flatnonzero(self._needs_reset)
        if restart.size:  # NEXT_STEP: these envs restart now; their action is ignored
            world.reset(restart)
        terminated, truncated = world.terminated[:, 0], world.truncated[:, 0]
        reward = world.reward[:, 0].copy()
        obs = world.obs[:, 0].copy()
        infos = vector_info(info_arrays(world, 0))
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if done.any():
                same_step_finals(obs, infos, done, self._restart)
        else:
            self._needs_reset = done
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, infos

    def _restart(self, rows: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        self.world.reset(rows)
        return self.world.obs[:, 0], vector_info(info_arrays(self.world, 0))

    def render(self):
        """``"rgb_array"``: by default (``render_env_index=None``) a tuple of every env's frame, each
        ``(480, 640, 3)`` uint8, as Gymnasium's ``SyncVectorEnv`` returns and its vector
        ``RecordVideo`` / ``HumanRendering`` wrappers expect; with ``render_env_index=i`` (a
        constructor keyword and attribute) only env i's frame, one array (cheaper for large B, but
        not what those wrappers take).  ``"human"``: that env's frame (env 0 for None) in a pygame
        window, returns None.

        Through ``gym.make_vec``, ``render_env_index`` (like ``autoreset_mode``) is a plain keyword in
        ``vector_entry_point`` mode, which refuses ``vector_kwargs``; ``sync`` / ``async`` pass plain
        keywords to each single env, which has no such keyword."""
        from vfl_env.render import render_env

        return render_env(self, self.render_env_index)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            from vfl_env.render import close_env

            close_env(self)
