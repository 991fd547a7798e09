"""``FormationVectorEnv``: B copies of the N-follower formation stepped as one batch."""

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
from vfl_env.envs.limits import MaxCycles
from vfl_env.envs.spaces import action_space, observation_space
from vfl_env.sim.actions import check_action
from vfl_env.sim.config import make_config, with_episode_limit
from vfl_env.sim.validate import check_seeds, check_steps
from vfl_env.sim.world import NonFiniteActions, World, info_arrays, observation_names


class FormationVectorEnv(MaxCycles, VectorEnv):
    """B independent copies of the ``formation_v1`` formation (N followers each) in one batch.

    | Import             | ``from vfl_env import FormationVectorEnv``                              |
    |--------------------|-------------------------------------------------------------------------|
    | API                | Gymnasium ``VectorEnv`` over copies, arrays ``(B, N, ...)``              |
    | Copies x agents    | ``num_envs`` = B formations of ``n_followers`` = N followers             |
    | Action shape       | ``(B, N, 2)`` in [-1, 1]: each follower's normalised (v, w)              |
    | Observation shape  | ``(B, N, D)`` float32, D that of the single env for the same ``sensing`` |
    | Equivalent to      | copy i = ``formation_v1.parallel_env(...)`` reset with ``seed + i``      |

    ## Description

    Copy ``i`` is, step for step and bit for bit, the PettingZoo ParallelEnv
    ``formation_v1.parallel_env(n_followers=N, **config)`` reset with ``seed + i`` and given the same
    actions: every step is one call of the fused step kernel (:class:`vfl_env.sim.World`) over the
    whole ``(B, N)`` state, and the copies that end are reset in one vectorised, counter-based call
    (copy i's stream is seeded ``seed + i``): no Python loop over copies or followers.  Each
    follower sees only its parent (``formation``: ``chain``, ``wedge`` or a parent list) through its
    own camera, with its own noise stream.

    ## Action Space

    ``action_space`` is ``Box(-1, 1, (B, N, 2), float32)``; ``single_action_space`` is one
    *follower's* ``Box(-1, 1, (2,), float32)`` (as the ParallelEnv's ``action_space(agent)``).
    Actions outside the box are clipped (the actuators saturate); NaN, inf or a shape other than
    ``(B, N, 2)`` raise ``ValueError`` (the whole batch is checked once per step).  The actions of
    followers that have ended are ignored: they stand still.

    ## Observation Space

    ``observation_space`` is ``(B, N, D)``; ``single_observation_space`` is one follower's
    ``Box((D,), float32)``, the single env's space (``observation_names`` lists the entries).
    A follower that has ended keeps observing its parent while it stands still; those rows carry
    no signal for learning (mask them with ``agent_mask``).

    ## Rewards

    ``(B, N)`` float64: each follower's reward as in the single env,
    ``exp(-e / error_scale) - effort_weight * |a|^2``; 0 for a follower that ended in an earlier step.

    ## Starting State

    As the ParallelEnv: the leader at the origin, each follower at its slot plus a uniform offset of
    half-width ``start_spread``.  ``reset(options=...)`` takes the ParallelEnv's options
    (``relative_state``, ``leader_pose``, ``params``, applied to every copy reset, or one row per
    copy reset: ``(R, N, 3)``, ``(R, 3)``, ``(R, n_params)``) and ``reset_mask``, a ``(B,)``
    bool array of the copies to reset (the others go on unchanged).

    ## Episode End

    ``terminated[i, k]`` is True in the step follower k of copy i collides with its parent
    (``|p| < r_min``), loses sight of it (``|p| > r_max``) or loses its parent (a parent's end
    terminates its whole subtree in the same step, ``end_reason`` PARENT_LOST); ``truncated[i, k]``
    is True for every follower still live after ``max_cycles`` steps (default ``max_steps``, i.e.
    30 s; ``max_episode_steps``, passed by ``gym.make_vec``, sets ``max_steps`` when it is not given).
    Both are False for a follower in any later step.  ``agent_mask`` (attribute, and
    ``info["agent_mask"]``) is the ``(B, N)`` bool array of followers still live after the step: the
    ParallelEnv's ``env.agents``.  A copy's episode is over when all its followers have ended
    (``env.agents`` empty); it then restarts by ``autoreset_mode``:

    - ``AutoresetMode.NEXT_STEP`` (default): the next step resets that copy and ignores its actions,
      with rewards 0 and no endings; ``agent_mask`` is all True again;
    - ``AutoresetMode.SAME_STEP``: the ending step already returns the new episode's first
      observation; the last one, ``(N, D)``, is in ``info["final_obs"][i]`` and its info in
      ``info["final_info"]`` (``_final_obs`` / ``_final_info`` mark the copies that ended).

    ## Info

    Gymnasium's vector form: one array per key with leading axes ``(B, N)`` and a ``(B,)`` ``_key``
    mask.  The keys are those of the ParallelEnv's per-agent info (``leader_pose`` is each follower's
    parent's pose; ``follower_pose``, ``leader_velocity``, ``follower_velocity``,
    ``relative_state``, ``formation_error``, ``visible``, ``end_reason``: the
    :class:`vfl_env.EndReason` codes, integers; ``true_camera`` ``(B, N, 5)`` when
    ``calibration_error > 0``), plus ``agent_mask``.  Ground truth, for metrics and tests, never
    for policies.  The reality-gap keywords act per follower as in the ParallelEnv, bit for bit
    (``docs/model.md``).

    ## Arguments

    ``num_envs`` (B >= 1), ``n_followers`` (N >= 1, default 3), ``autoreset_mode``, ``max_cycles``
    (episode length in steps, a mutable attribute as in the ParallelEnv), ``max_episode_steps``,
    ``render_env_index`` (None, the default: ``render()`` gives a tuple of every copy's frame, as
    Gymnasium's vector wrappers expect; an index: that copy's frame only), ``render_agent`` (the
    follower whose camera image the frame shows), and every field of
    :class:`vfl_env.sim.WorldConfig`.

    >>> from vfl_env import FormationVectorEnv
    >>> env = FormationVectorEnv(num_envs=4, n_followers=3, formation="wedge")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.single_observation_space.shape, env.action_space.shape
    ((4, 3, 5), (5,), (4, 3, 2))
    >>> obs, rewards, terminated, truncated, info = env.step(env.action_space.sample())
    >>> rewards.shape, info["agent_mask"].shape
    ((4, 3), (4, 3))

    ## Version History

    * v1 (with the other env kinds): counter-based starts and a leaner noise stream, same
      distributions; observations for a given seed differ from v0.  Integer ``end_reason`` codes.
    * v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 20,
                                "autoreset_mode": AutoresetMode.NEXT_STEP}
    _renderer = None  # made by the first render() (vfl_env.render is imported only then)

    def __init__(
        self,
        num_envs: int = 1,
        n_followers: int = 3,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        max_cycles: int | None = None,
        max_episode_steps: int | None = None,
        render_env_index: int | None = None,
        render_agent: int | str = 0,
        **config: Any,
    ):
        self.num_envs = check_batch(num_envs, n_followers)  # before the batched spaces are allocated
        mode = check_autoreset_mode(autoreset_mode)
        config = with_episode_limit(config, max_cycles=max_cycles, max_episode_steps=max_episode_steps)
        self.config = make_config(n_followers=n_followers, **config)
        self.n_followers = self.config.n_followers
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.render_mode = self.config.render_mode
        self.render_env_index = check_render_env_index(render_env_index, self.num_envs, "a copy")
        self.possible_agents = [f"follower_{i}" for i in range(self.n_followers)]
        index_ok = (isinstance(render_agent, (int, np.integer)) and not isinstance(render_agent, bool)
                    and 0 <= render_agent < self.n_followers)
        if not (index_ok or render_agent in self.possible_agents):
            raise ValueError(f"render_agent must be a follower index in 0..{self.n_followers - 1} or one of "
                             f"{self.possible_agents}, got {render_agent!r}")
        self.render_agent = render_agent
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = action_space()
        b, n = self.num_envs, self.n_followers
        self.observation_space = batch_space(batch_space(self.single_observation_space, n), b)
        self.action_space = batch_space(batch_space(self.single_action_space, n), b)
        self.observation_names = observation_names(self.config)
        self.world = World(self.config, batch=b)
        self._needs_reset = np.zeros(b, dtype=bool)
        self.agent_mask = np.zeros((b, n), dtype=bool)

    @property
    def unwrapped(self):
        return self

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        seeds = check_seeds(seed, self.num_envs)
        super().reset(seed=seeds[0] if seed is not None and not isinstance(seed, (list, tuple)) else None)
        # as the ParallelEnv, a None seed keeps each copy's stream going (its next episode)
        rows = reset_rows(self.world, self.np_random, seed, options)
        self.agent_mask[rows] = True
        self._needs_reset[rows] = False
        infos = self._vector_info(info_arrays(self.world))
        if self.render_mode == "human":
            self.render()
        return self.world.obs.copy(), infos

    def step(self, actions):
        check_steps(self.max_cycles, "max_cycles")  # a mutable attribute, as in the ParallelEnv
        b, n = self.num_envs, self.n_followers
        world = self.world
        if type(actions) is np.ndarray and actions.shape == (b, n, 2) and actions.dtype.kind == "f":
            world.action[:] = actions
        else:
            world.action[:] = check_action(actions, (b, n, 2), name="actions")
        try:
            # the world's step counter is the cycle count; truncate at max_cycles, not the config horizon
            world.step(horizon=self.max_cycles)
        except NonFiniteActions:  # a maneuver's own error passes through
            raise ValueError(f"actions must be finite (no NaN or inf), got {actions!r}") from None
        if self._needs_reset.any():  # NEXT_STEP: these copies restart now; their actions are ignored
            world.reset(np.flatnonzero(self._needs_reset))
        terminated, truncated = world.terminated, world.truncated  # the kernel ends only live followers
        reward = world.reward.copy()  # 0 for followers that ended earlier, and at a reset
        self.agent_mask = world.alive & ~truncated
        arrays = info_arrays(world)
        obs = world.obs.copy()
        done = ~self.agent_mask.any(axis=1)
        infos = self._vector_info(arrays)
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if done.any():
                same_step_finals(obs, infos, done, self._restart)
        else:
            self._needs_reset = done
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, infos

    def _vector_info(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Batched info arrays ``(B, N, ...)`` and ``agent_mask``, with ``(B,)`` ``_key`` masks."""
        return vector_info({**arrays, "agent_mask": self.agent_mask.copy()})  # info_arrays' are fresh

    def _restart(self, rows: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        self.world.reset(rows)
        self.agent_mask[rows] = True
        return self.world.obs, self._vector_info(info_arrays(self.world))

    def render(self):
        """``"rgb_array"``: a tuple of every copy's frame (``render_env_index=None``, the default, as
        Gymnasium's vector ``RecordVideo`` expects), or with ``render_env_index=i`` copy i's frame
        only, the whole formation from above with follower ``render_agent``'s camera image,
        ``(480, 640, 3)`` uint8; ``"human"``: that copy's frame (copy 0
        for None) in a pygame window, returns None."""
        from vfl_env.render import agent_index, render_env

        return render_env(self, self.render_env_index, agent_index(self, self.render_agent))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            from vfl_env.render import close_env

            close_env(self)
