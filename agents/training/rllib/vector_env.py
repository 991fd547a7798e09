"""B formations of one :class:`vfl_env.FormationVectorEnv` batch as one RLlib ``MultiAgentEnv``.

Agents are ``copy{c}_follower_{k}`` for ``c < B`` copies and ``k < N`` followers, every one mapped to
the shared policy; one ``step`` moves all B formations in one batched kernel call.  The B copies
run one episode in lockstep: a follower leaves ``agents`` when it ends (as in the PettingZoo env),
a copy whose followers have all ended waits (the vector env's NEXT_STEP autoreset restarts it, and
what it does until the others end is not reported), and the episode ends, ``"__all__"``, when no
follower of any copy is left; RLlib's next ``reset`` restarts all copies.  Step ``info`` dicts are
empty (the ground truth is in the PettingZoo wrapper's infos); observations, rewards and endings are
the vector env's, i.e. those of ``formation_v1.parallel_env`` copy for copy.

``groups`` (dicts of env keywords over ``config``, e.g. the training groups of
:mod:`agents.training.rllib.env`) gives one vector env per group, played in turn, one episode each, starting
at group ``offset``; a seeded ``reset(seed=s)`` seeds group g's vector env with
``s + GROUP_SEED_STRIDE * g``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

__all__ = ["FormationVectorMultiAgentEnv", "GROUP_SEED_STRIDE"]

#: seed offset between the groups' envs of one env (here and in :mod:`agents.training.rllib.env`)
GROUP_SEED_STRIDE = 100_003


class FormationVectorMultiAgentEnv(MultiAgentEnv):
    """``copies`` formations of ``n_followers`` each (``config``: the env keywords) as one episode."""

    def __init__(self, copies: int = 8, n_followers: int = 3, *, groups: Sequence[dict] = ({},),
                 offset: int = 0, **config: Any):
        super().__init__()
        from vfl_env import FormationVectorEnv

        if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
            raise ValueError(f"copies must be an integer >= 1, got {copies!r}")
        if not groups:
            raise ValueError("groups must hold at least one dict of env keywords, got an empty sequence")
        self.venvs = [FormationVectorEnv(num_envs=copies, n_followers=n_followers, **{**config, **g})
                      for g in groups]
        self.venv = self.venvs[0]
        self._next = int(offset)
        self.copies, self.n = copies, self.venv.config.n_followers
        self.possible_agents = [f"copy{c}_follower_{k}" for c in range(copies) for k in range(self.n)]
        self._ids = np.array(self.possible_agents, dtype=object).reshape(copies, self.n)
        self._index = {a: divmod(j, self.n) for j, a in enumerate(self.possible_agents)}
        self.agents = []
        obs_space, act_space = self.venv.single_observation_space, self.venv.single_action_space
        self.observation_spaces = dict.fromkeys(self.possible_agents, obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, act_space)
        self.observation_space = gym.spaces.Dict(self.observation_spaces)
        self.action_space = gym.spaces.Dict(self.action_spaces)
        self.observation_names = self.venv.observation_names
        self._live = np.zeros((copies, self.n), dtype=bool)
        self._u = np.zeros((copies, self.n, 2), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):

        if seed is not None and len(self.venvs) > 1:
            for g, venv in enumerate(self.venvs):
                venv.reset(seed=int(seed) + GROUP_SEED_STRIDE * g)
            seed = None
        self.venv = self.venvs[self._next % len(self.venvs)]
        self._next += 1
        obs, _ = self.venv.reset(seed=seed, options=options)
        self._live[:] = True
        self.agents = list(self.possible_agents)
        return {a: obs[c, k] for a, (c, k) in self._index.items()}, {a: {} for a in self.agents}

    def step(self, action_dict: dict[str, Any]):
        unknown = set(action_dict) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents not in env.agents: {sorted(unknown)[:5]}")
        self._u[:] = 0.0
        for a, act in action_dict.items():
            c, k = self._index[a]
            self._u[c, k] = act
        obs, rew, term, trunc, _ = self.venv.step(self._u)
        live = self._live
        rows, cols = np.nonzero(live)
        ids = self._ids[rows, cols]
        observations = dict(zip(ids, obs[rows, cols]))
        rewards = dict(zip(ids, rew[rows, cols].tolist()))
        terminateds = dict(zip(ids, term[rows, cols].tolist()))
        truncateds = dict(zip(ids, trunc[rows, cols].tolist()))
        self._live = live & ~(term | trunc)
        over = not self._live.any()
        ended_by_term = bool(term[live].any())
        terminateds["__all__"] = over and ended_by_term
        truncateds["__all__"] = over and not ended_by_term
        self.agents = self._ids[self._live].tolist()
        return observations, rewards, terminateds, truncateds, {a: {} for a in ids}

    def close(self):
        for venv in self.venvs:
            venv.close()
