"""The multi-follower PettingZoo ParallelEnv behind ``vfl_env.formation_v0``."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from vfl_env.envs.spaces import action_space, observation_space
from vfl_env.sim.actions import action_to_velocity, check_action
from vfl_env.sim.config import make_config
from vfl_env.sim.world import World, info_arrays, observation_names, sample_start


class FormationParallelEnv(ParallelEnv):
    """N unicycle followers in a formation behind a scripted leader, each with its own camera.

    | Import             | ``from vfl_env import formation_v0``                          |
    |--------------------|---------------------------------------------------------------|
    | Actions            | Continuous                                                    |
    | Parallel API       | Yes (``formation_v0.parallel_env``); AEC via ``formation_v0.env`` |
    | Agents             | ``agents = ['follower_0', ..., 'follower_{N-1}']``            |
    | Action shape       | (2,) in [-1, 1]: normalised (v, w), as the single env         |
    | Observation shape  | that of the single env for the same ``sensing``               |

    Each follower sees only its own parent (``formation``: ``chain``, ``wedge`` or a parent list)
    through its own camera, with its own noise; ``leader_velocity="known"`` reports the parent's
    velocity (the leader's command, or a follower parent's velocity over the last step, zero
    before its first step).  Rewards
    and ``info`` are per agent and mean what they mean in the single env; ``info["leader_pose"]``
    is the agent's parent's pose.

    A follower that collides with its parent (``|p| < r_min``) or loses sight of it
    (``|p| > r_max``) is terminated and leaves ``agents`` in that step; it then stands still.
    Every follower below it in the tree loses its leader in the same step: it is terminated too,
    with ``info["end_reason"] = "parent_lost"``.  All remaining agents are truncated after
    ``max_cycles`` steps (default ``max_steps``, i.e. 30 s).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "name": "formation_v0",
                                "render_fps": 20, "is_parallelizable": True}
    _renderer = None  # made by the first render() (vfl_env.render is imported only then)
    render_agent: int | str = 0
    """The follower (index or name) whose camera image render() shows in its inset."""

    def __init__(self, n_followers: int = 3, max_cycles: int | None = None, **config: Any):
        self.config = make_config(n_followers=n_followers, **config)
        self.render_mode = self.config.render_mode
        self.possible_agents = [f"follower_{i}" for i in range(self.config.n_followers)]
        self.agents: list[str] = []
        self.max_cycles = self.config.horizon if max_cycles is None else int(max_cycles)
        self.observation_names = observation_names(self.config)
        self.world = World(self.config, batch=1)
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
        if seed is not None:
            self._rng, _ = _np_random(seed)
        self.world.reset(np.array([0]), [sample_start(self.config, self._rng, options)])
        self.agents = list(self.possible_agents)
        obs = self.world.observe()[0]
        infos = _per_agent(info_arrays(self.world), self.agents, range(self.num_agents))
        if self.render_mode == "human":
            self.render()
        return {a: obs[i] for i, a in enumerate(self.agents)}, infos

    def step(self, actions: dict[str, Any]):
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents not in env.agents: {sorted(unknown)}; live: {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions must hold one action for every live agent; missing: {missing}")
        u = np.zeros((1, self.config.n_followers, 2))
        for a, act in actions.items():
            i = self.possible_agents.index(a)
            u[0, i] = action_to_velocity(check_action(act, (2,), name=f"actions[{a!r}]"),
                                         self.config.v_max, self.config.w_max)
        # the world's step counter is the cycle count; truncate at max_cycles, not the config horizon
        result = self.world.step(u)
        idx = [self.possible_agents.index(a) for a in self.agents]
        obs = self.world.observe()[0]
        truncate = self.world.steps[0] >= self.max_cycles
        terminations = {a: bool(result.terminated[0, i]) for a, i in zip(self.agents, idx)}
        truncations = {a: bool(truncate and not terminations[a]) for a in self.agents}
        rewards = {a: float(result.reward[0, i]) for a, i in zip(self.agents, idx)}
        observations = {a: obs[i] for a, i in zip(self.agents, idx)}
        infos = _per_agent(info_arrays(self.world, result), self.agents, idx)
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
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


def _np_random(seed):
    from gymnasium.utils import seeding

    return seeding.np_random(seed)


def _per_agent(arrays: dict[str, np.ndarray], agents, idx) -> dict[str, dict]:
    out = {}
    for a, i in zip(agents, idx):
        info = {k: v[0, i] for k, v in arrays.items()}
        info["formation_error"] = float(info["formation_error"])
        info["visible"] = bool(info["visible"])
        info["end_reason"] = str(info["end_reason"])
        out[a] = info
    return out
