"""The multi-follower PettingZoo ParallelEnv behind ``vfl_env.formation_v1``."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from vfl_env.envs.limits import MaxCycles
from vfl_env.envs.spaces import action_space, observation_space
from vfl_env.sim.actions import check_action
from vfl_env.sim.config import make_config, with_episode_limit
from vfl_env.sim.end_reason import TERMINATING, EndReason
from vfl_env.sim.noise import stream_seed
from vfl_env.sim.validate import ResetNeeded, check_seed, check_steps
from vfl_env.sim.world import World, observation_names, reset_options

_NONE, _TIME_LIMIT = EndReason.NONE, EndReason.TIME_LIMIT  # read once: an Enum member lookup costs ~0.2 us


class FormationParallelEnv(MaxCycles, ParallelEnv):
    """N unicycle followers in a formation behind a scripted leader, each with its own camera.

    | Import             | ``from vfl_env import formation_v1``                          |
    |--------------------|---------------------------------------------------------------|
    | Actions            | Continuous                                                    |
    | Parallel API       | Yes (``formation_v1.parallel_env``); AEC via ``formation_v1.env`` |
    | Agents             | ``agents = ['follower_0', ..., 'follower_{N-1}']``            |
    | Action shape       | (2,) in [-1, 1]: normalised (v, w), as the single env         |
    | Observation shape  | that of the single env for the same ``sensing``               |

    Each follower sees only its own parent (``formation``: ``chain``, ``wedge`` or a parent list)
    through its own camera, with its own noise; ``leader_velocity="known"`` reports the parent's
    velocity (the leader's command, or a follower parent's velocity over the last step, zero
    before its first step).  Rewards
    and ``info`` are per agent and mean what they mean in the single env; ``info["leader_pose"]``
    is the agent's parent's pose.

    ## Episode End

    A follower that collides with its parent (``|p| < r_min``) or loses sight of it
    (``|p| > r_max``) is terminated and leaves ``agents`` in that step; it then stands still.
    Every follower below it in the tree loses its leader in the same step: it is terminated too,
    with ``info["end_reason"] = EndReason.PARENT_LOST``.  All remaining agents are truncated after
    ``max_cycles`` steps (default ``max_steps``, i.e. 30 s), with ``EndReason.TIME_LIMIT``;
    ``max_cycles`` is ``config.horizon`` (giving or setting it sets ``max_steps``).
    ``info["end_reason"]`` is an integer code of :class:`vfl_env.EndReason`:

    ====  ===============  ======================================================
    code  name             meaning
    ====  ===============  ======================================================
    0     ``NONE``         the episode goes on for this agent
    1     ``COLLISION``    ``|p| < r_min`` (terminated)
    2     ``LOST_SIGHT``   ``|p| > r_max`` (terminated)
    3     ``PARENT_LOST``  its parent ended in this step or earlier (terminated)
    4     ``TIME_LIMIT``   ``max_cycles`` reached (truncated)
    ====  ===============  ======================================================

    ## Starting State

    Seeding is counter-based as in the single env: ``reset(seed=s)`` starts the stream ``seed_key(s)``
    and each later ``reset()`` its next episode; all followers' starts and noise come from it.
    ``reset(options=...)`` takes the single env's keys: ``relative_state`` (one ``(x1, x2, x3)``
    for every follower, or N rows), ``leader_pose`` ``(x, y, theta)`` and ``params``, the
    maneuver's per-episode parameters ``(n_params,)`` instead of the episode's draw.

    ## Reality gap

    The reality-gap keywords (``latency_steps``, ``latency_jitter``, ``actuator_tau``, ``accel_max``,
    ``slip_std``, ``calibration_error``; off by default) act per follower as in the single env: each
    has its own latency buffer, actuators, slip draws and true camera (drawn per episode, with the
    true baseline of its own parent's markers, in ``info[agent]["true_camera"]`` when
    ``calibration_error > 0``).  See ``docs/model.md``.

    ## Version History

    * v1 (of the env, the PettingZoo name stays ``formation_v1`` until the coordinated rename):
      counter-based starts and a leaner noise stream, same distributions; observations for a given
      seed differ from v0.  ``info["end_reason"]`` is an integer code (v0: a string).
    * v0: initial release.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "name": "formation_v1",
                                "render_fps": 20, "is_parallelizable": True}
    _renderer = None  # made by the first render() (vfl_env.render is imported only then)
    render_agent: int | str = 0
    """The follower (index or name) whose camera image render() shows in its inset."""

    def __init__(self, n_followers: int = 3, max_cycles: int | None = None, **config: Any):
        config = with_episode_limit(config, max_cycles=max_cycles)
        self.config = make_config(n_followers=n_followers, **config)
        self.render_mode = self.config.render_mode
        self.possible_agents = [f"follower_{i}" for i in range(self.config.n_followers)]
        self.agents: list[str] = []
        self.observation_names = observation_names(self.config)
        self.world = World(self.config, batch=1)
        self._row = np.zeros(1, dtype=np.int64)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._live = np.arange(0)
        self._obs_space = observation_space(self.config)
        self._act_space = action_space()
        self._rng, _ = _np_random(None)

    @functools.cache
    def observation_space(self, agent: str):
        return self._obs_space

    @functools.cache
    def action_space(self, agent: str):
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        seed = check_seed(seed)
        if seed is not None:
            self._rng, _ = _np_random(seed)
        self.world.seed(self._row, (stream_seed(seed),), self._rng)
        self.world.reset(self._row, **reset_options(options))
        self.agents = list(self.possible_agents)
        self._live = np.arange(self.num_agents)
        obs = self.world.obs[0].copy()
        infos = dict(zip(self.agents, self.world.infos(0, range(self.num_agents))))
        if self.render_mode == "human":
            self.render()
        return {a: obs[i] for i, a in enumerate(self.agents)}, infos

    def _actions(self, actions: dict[str, Any]) -> np.ndarray:
        """The live agents' actions as one ``(n_live, 2)`` array; checked in one go, and agent by
        agent only to say what is wrong."""
        agents = self.agents
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict {{agent: action}} over env.agents {agents}, "
                             f"got {type(actions).__name__} {actions!r}")
        if len(actions) == len(agents):
            try:  # float arrays in one go; anything else (lists, ints, bools, strings) agent by agent
                given = [actions[a] for a in agents]
                arr = np.asarray(given, dtype=float) if all(
                    type(g) is np.ndarray and g.dtype.kind == "f" for g in given) else None
            except (KeyError, TypeError, ValueError):
                arr = None
            if arr is not None and arr.shape == (len(agents), 2):
                return arr  # the kernel refuses NaN and inf; step() then says whose action it was
        unknown = set(actions) - set(agents)
        if unknown:
            raise ValueError(f"actions for agents not in env.agents: {sorted(unknown)}; live: {agents}")
        missing = [a for a in agents if a not in actions]
        if missing:
            raise ValueError(f"actions must hold one action for every live agent; missing: {missing}")
        return np.array([check_action(actions[a], (2,), name=f"actions[{a!r}]") for a in agents])

    def step(self, actions: dict[str, Any]):
        if not self.agents:  # never reset (an error), or every agent has ended (PettingZoo: warn)
            if (self.world.episodes < 0).any():
                raise ResetNeeded("FormationParallelEnv.step() called before reset(): call reset() first")
            warnings.warn("step() called after all agents are terminated or truncated; call reset() "
                          "first (nothing moves)", stacklevel=2)
            return {}, {}, {}, {}, {}
        check_steps(self.max_cycles, "max_cycles")  # a mutable attribute (PettingZoo's API test sets it)
        arr = self._actions(actions)
        world, agents, live = self.world, self.agents, self._live
        world.action[0, live] = arr
        try:  # the world's step counter is the cycle count; truncate at max_cycles, not the config horizon
            world.step(horizon=self.max_cycles)
        except ValueError:  # a NaN or inf action (nothing has moved): name the agent
            for a in agents:
                check_action(actions[a], (2,), name=f"actions[{a!r}]")
            raise
        obs = world.obs[0].copy()
        reasons = world.reason[0].tolist()
        reward = world.reward[0].tolist()
        idx = live.tolist()
        observations = {a: obs[i] for a, i in zip(agents, idx)}
        rewards = {a: reward[i] for a, i in zip(agents, idx)}
        terminations = {a: reasons[i] in TERMINATING for a, i in zip(agents, idx)}
        truncations = {a: reasons[i] == _TIME_LIMIT for a, i in zip(agents, idx)}
        infos = dict(zip(agents, world.infos(0, idx)))
        if any(reasons[i] for i in idx):
            keep = [k for k, i in enumerate(idx) if reasons[i] == _NONE]
            self.agents = [agents[k] for k in keep]
            self._live = live[keep]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def render(self):
        """The whole formation from above, with follower ``render_agent``'s raw camera image:
        ``"rgb_array"`` returns a ``(480, 640, 3)`` uint8 frame, ``"human"`` shows it (pygame)."""
        from vfl_env.render import agent_index, render_env

        return render_env(self, 0, agent_index(self, self.render_agent))

    def close(self):
        if self._renderer is not None:
            from vfl_env.render import close_env

            close_env(self)


def checked_aec(par_env: FormationParallelEnv):
    """``parallel_to_aec(par_env)`` that checks each agent's action in that agent's own ``step`` (the
    plain wrapper keeps the actions until the last agent's turn, so a NaN action of follower_0 was
    reported at follower_N-1's step)."""
    from pettingzoo.utils.conversions import parallel_to_aec_wrapper

    class FormationAECEnv(parallel_to_aec_wrapper):
        def step(self, action):
            agent = self.agent_selection
            if not (self.terminations.get(agent) or self.truncations.get(agent)):
                check_action(action, (2,), name=f"action of {agent!r}")
            super().step(action)

    return FormationAECEnv(par_env)


def _np_random(seed):
    from gymnasium.utils import seeding

    return seeding.np_random(seed)

