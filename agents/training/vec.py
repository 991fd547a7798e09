"""Stable-Baselines3 ``VecEnv`` adapters (SB3 cannot train on Gymnasium vector or PettingZoo envs).

:class:`VectorEnvAdapter`
    One or more Gymnasium ``VectorEnv`` with ``AutoresetMode.SAME_STEP`` (for example
    :class:`vfl_env.FollowTheLeaderVectorEnv`), concatenated into one SB3 ``VecEnv``.  A finished
    slot's ``info["final_obs"]`` becomes SB3's ``info["terminal_observation"]`` and
    ``info["TimeLimit.truncated"]`` is ``truncated and not terminated``, so SB3 bootstraps the value
    of time-limit endings and not of real terminations.

:class:`FormationVectorAdapter`
    One or more :class:`vfl_env.FormationVectorEnv` (``AutoresetMode.SAME_STEP``), with parameter
    sharing: each (copy, follower) pair is one slot, slot ``c * N + k`` being follower ``k`` of copy
    ``c`` of the concatenation, all ``B * N`` slots stepped in one call per env (no Python loop over
    copies).  Seeding and the episode rule are those of :class:`ParallelEnvAdapter` below, and the
    two give identical slots for identical copies (``tests/agents/training/test_vec.py``).  ``info``
    holds, for a slot whose episode ended, ``terminal_observation``, ``TimeLimit.truncated`` and
    that follower's ground truth of the ending step (as the env's info); it is empty otherwise.

:class:`ParallelEnvAdapter`
    Copies of a PettingZoo ``ParallelEnv`` with parameter sharing: each (copy, agent) pair is one
    slot, slot ``c * n_agents + k`` being agent ``possible_agents[k]`` of copy ``c``.  Every copy is
    its own instance, reset with its own seed (``seed + c``), so copies do not run in lockstep.

    *Episode rule.*  PettingZoo agents can leave one at a time, but an SB3 slot must always hold a
    live agent.  So when any agent of a copy ends (terminated or truncated), the whole copy's episode
    ends in that step: every agent that ended reports ``done`` with its own flags
    (``TimeLimit.truncated`` is True only for a time-limit ending), every agent still alive reports
    ``done`` with ``TimeLimit.truncated=True`` (it did not fail, SB3 bootstraps it from its
    ``terminal_observation``), and the copy is reset in the same step.

SuperSuit's SB3 conversion is not used: it cannot be seeded, turns truncation into termination,
and clones one instance into lockstep copies (``shared/PITFALLS.md``).

>>> from gymnasium.vector import AutoresetMode
>>> from agents.training.vec import FormationVectorAdapter, ParallelEnvAdapter
>>> from vfl_env import FormationVectorEnv, formation_v1
>>> venv = ParallelEnvAdapter([formation_v1.parallel_env(n_followers=2) for _ in range(2)])
>>> venv.seed(0)
[0, 1]
>>> venv.reset().shape
(4, 5)
>>> fast = FormationVectorAdapter(FormationVectorEnv(num_envs=2, n_followers=2,
...                                                  autoreset_mode=AutoresetMode.SAME_STEP))
>>> _ = fast.seed(0), venv.seed(0)
>>> bool((fast.reset() == venv.reset()).all())   # the same slots, in one batched call
True
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

__all__ = ["VectorEnvAdapter", "FormationVectorAdapter", "ParallelEnvAdapter", "info_to_list"]


def info_to_list(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector info (one array per key, with ``_key`` masks) as ``n`` per-env dicts."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = info.get("_" + key)
        for i in range(n):
            if mask is None or mask[i]:
                out[i][key] = value[i]
    return out


def _spaces_equal(a, b) -> bool:
    return (a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.low, b.low)
            and np.array_equal(a.high, b.high))


def _target_list(indices: VecEnvIndices, num_envs: int) -> list[int]:
    """SB3's ``indices`` argument (None, an int or a sequence) as a list of env indices."""
    if indices is None:
        return list(range(num_envs))
    if isinstance(indices, int):
        return [indices]
    return list(indices)


def _check_autoreset(j: int, env: Any) -> None:
    mode = env.metadata.get("autoreset_mode")
    if mode != AutoresetMode.SAME_STEP:
        raise ValueError(f"envs[{j}] must use autoreset_mode=AutoresetMode.SAME_STEP, got {mode!r}")


def _check_spaces(j: int, env: Any, first: Any) -> None:
    for what in ("single_observation_space", "single_action_space"):
        if not _spaces_equal(getattr(env, what), getattr(first, what)):
            raise ValueError(
                f"envs[{j}].{what} {getattr(env, what)} differs from envs[0].{what} "
                f"{getattr(first, what)}; concatenated envs must share their spaces"
            )


def _copy_seeds(seed: int | None, n_copies: int) -> list[int]:
    """``seed + c`` for copy ``c`` (a random ``seed`` if None)."""
    if seed is None:
        seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
    return [seed + c for c in range(n_copies)]


class _Slots:
    """SB3's queries on sub-envs, for the adapters below: slot ``i`` is addressed through the env that
    holds it (:meth:`_env_of`), as a whole; ``_members`` are the envs :meth:`close` closes."""

    num_envs: int
    _actions: np.ndarray | None

    def _members(self) -> list:
        raise NotImplementedError

    def _env_of(self, i: int) -> Any:
        raise NotImplementedError

    def close(self) -> None:
        for env in self._members():
            env.close()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def _targets(self, indices: VecEnvIndices) -> list[int]:
        return _target_list(indices, self.num_envs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self._env_of(i), attr_name) for i in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._targets(indices):
            setattr(self._env_of(i), attr_name, value)

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs) -> list[Any]:
        return [getattr(self._env_of(i), method_name)(*args, **kwargs) for i in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]


class _BatchedSlots(_Slots):
    """Adapters whose slots ``offsets[j] ..`` belong to batched env ``envs[j]``."""

    envs: list
    offsets: np.ndarray
    observation_space: Any

    def _members(self) -> list:
        return self.envs

    def _env_of(self, i: int) -> Any:
        return self.envs[int(np.searchsorted(self.offsets, i, side="right") - 1)]

    def _reset_envs(self, per_env: list[tuple[list, dict | None]]) -> np.ndarray:
        """Reset ``envs[j]`` with its ``(seeds, options)`` (no seed if every one is None); the
        observations of every slot, concatenated."""
        obs = []
        for env, (seeds, options) in zip(self.envs, per_env):
            o, _ = env.reset(seed=None if all(s is None for s in seeds) else seeds, options=options or None)
            obs.append(o.reshape((-1, *self.observation_space.shape)))
        self._reset_seeds()
        self._reset_options()
        return np.concatenate(obs).astype(self.observation_space.dtype, copy=False)


class VectorEnvAdapter(_BatchedSlots, VecEnv):
    """Gymnasium ``VectorEnv`` (SAME_STEP autoreset) -> SB3 ``VecEnv``; several are concatenated.

    ``envs``: one vector env or a sequence of them, all with the same single observation and action
    spaces (they may differ in any other setting: maneuver, slot, noise, ...).  ``seed(s)`` then
    ``reset()`` seeds sub-env ``j`` of the whole concatenation with ``s + j``.
    """

    def __init__(self, envs: VectorEnv | Sequence[VectorEnv]):
        self.envs = [envs] if isinstance(envs, VectorEnv) else list(envs)
        if not self.envs:
            raise ValueError("envs must hold at least one VectorEnv, got none")
        first = self.envs[0]
        for j, env in enumerate(self.envs):
            _check_autoreset(j, env)
            _check_spaces(j, env, first)
        self.sizes = [env.num_envs for env in self.envs]
        self.offsets = np.cumsum([0] + self.sizes)
        self.render_mode = None
        super().__init__(int(self.offsets[-1]), first.single_observation_space, first.single_action_space)
        self._actions: np.ndarray | None = None

    def _split(self, values: Sequence) -> list[list]:
        return [list(values[a:b]) for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    def reset(self) -> np.ndarray:
        per_env = zip(self._split(self._seeds), self._split(self._options))
        return self._reset_envs([(seeds, options[0] if options else None) for seeds, options in per_env])

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs_parts, rewards, dones, infos = [], [], [], []
        for env, a, b in zip(self.envs, self.offsets[:-1], self.offsets[1:]):
            obs, reward, terminated, truncated, info = env.step(self._actions[a:b])
            n = env.num_envs
            done = np.logical_or(terminated, truncated)
            per = info_to_list(info, n)
            final_obs = info.get("final_obs")
            final_info = info.get("final_info")
            final = info_to_list(final_info, n) if final_info is not None else None
            for i in np.flatnonzero(done):
                if final is not None:  # the ending step's info, not the new episode's
                    per[i] = final[i]
                per[i]["terminal_observation"] = np.asarray(final_obs[i])
                per[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            obs_parts.append(obs)
            rewards.append(np.asarray(reward, dtype=np.float32))
            dones.append(done)
            infos.extend(per)
        self._actions = None
        return (np.concatenate(obs_parts).astype(self.observation_space.dtype, copy=False),
                np.concatenate(rewards), np.concatenate(dones), infos)




class FormationVectorAdapter(_BatchedSlots, VecEnv):
    """:class:`vfl_env.FormationVectorEnv` (SAME_STEP autoreset) -> SB3 ``VecEnv``, one slot per
    (copy, follower); several envs are concatenated.

    ``envs``: one env or a sequence of them, all with the same ``n_followers`` and per-follower
    spaces (they may differ in any other setting: maneuver, noise, formation, ...).  ``seed(s)`` then
    ``reset()`` seeds copy ``c`` of the whole concatenation with ``s + c``.  See the module
    docstring for the episode rule.
    """

    def __init__(self, envs: Any):
        self.envs = list(envs) if isinstance(envs, (list, tuple)) else [envs]
        if not self.envs:
            raise ValueError("envs must hold at least one FormationVectorEnv, got none")
        first = self.envs[0]
        for j, env in enumerate(self.envs):
            if not hasattr(env, "agent_mask") or not hasattr(env, "n_followers"):
                raise ValueError(f"envs[{j}] must be a vfl_env.FormationVectorEnv, got {type(env).__name__}")
            _check_autoreset(j, env)
            if env.n_followers != first.n_followers:
                raise ValueError(f"envs[{j}].n_followers={env.n_followers} differs from envs[0]'s "
                                 f"{first.n_followers}; concatenated envs must share it")
            _check_spaces(j, env, first)
        self.n_agents = first.n_followers
        self.copy_offsets = np.cumsum([0] + [env.num_envs for env in self.envs])
        self.offsets = self.copy_offsets * self.n_agents
        self.render_mode = None
        super().__init__(int(self.offsets[-1]), first.single_observation_space, first.single_action_space)
        self._actions: np.ndarray | None = None

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed copy ``c`` with ``seed + c`` at the next ``reset()``; returns the copies' seeds."""
        seeds = _copy_seeds(seed, int(self.copy_offsets[-1]))
        self._seeds = [s for s in seeds for _ in range(self.n_agents)]
        return seeds

    def reset(self) -> np.ndarray:
        n = self.n_agents
        return self._reset_envs([([self._seeds[c * n] for c in range(c0, c1)], self._options[c0 * n])
                                 for c0, c1 in zip(self.copy_offsets[:-1], self.copy_offsets[1:])])

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        n = self.n_agents
        obs_parts, rewards, dones = [], [], []
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for env, a, b in zip(self.envs, self.offsets[:-1], self.offsets[1:]):
            actions = self._actions[a:b].reshape(env.num_envs, n, -1)
            obs, reward, terminated, truncated, info = env.step(actions)
            ended = (terminated | truncated).any(axis=1)  # a copy's episode ends with its first agent
            if ended.any():
                auto = info.get("_final_obs", np.zeros(env.num_envs, dtype=bool))
                final_info = info.get("final_info", {})
                for c in np.flatnonzero(ended):
                    last = info["final_obs"][c] if auto[c] else obs[c].copy()
                    truth = final_info if auto[c] else info
                    for k in range(n):
                        per = {key: v[c, k] for key, v in truth.items()
                               if not key.startswith("_") and key not in ("final_obs", "final_info")}
                        per["terminal_observation"] = last[k]
                        per["TimeLimit.truncated"] = not bool(terminated[c, k])
                        infos[a + c * n + k] = per
                partial = ended & ~auto
                if partial.any():  # copies with agents still live restart now too (with their own rng)
                    obs, _ = env.reset(options={"reset_mask": partial})
            obs_parts.append(obs.reshape(-1, obs.shape[-1]))
            rewards.append(reward.reshape(-1).astype(np.float32))
            dones.append(np.repeat(ended, n))
        self._actions = None
        return (np.concatenate(obs_parts).astype(self.observation_space.dtype, copy=False),
                np.concatenate(rewards), np.concatenate(dones), infos)


class ParallelEnvAdapter(_Slots, VecEnv):
    """Copies of a PettingZoo ``ParallelEnv`` -> SB3 ``VecEnv``, one slot per (copy, agent).

    ``copies``: distinct env instances (or a factory ``make()`` and ``n_copies``), all with the same
    ``possible_agents`` and per-agent spaces.  See the module docstring for the episode rule.
    """

    def __init__(self, copies: Sequence[Any] | Callable[[], Any], n_copies: int | None = None):
        if callable(copies):
            if n_copies is None or n_copies < 1:
                raise ValueError(f"n_copies must be an integer >= 1 with a factory, got {n_copies!r}")
            copies = [copies() for _ in range(n_copies)]
        self.copies = list(copies)
        if not self.copies:
            raise ValueError("copies must hold at least one ParallelEnv, got none")
        if len({id(c) for c in self.copies}) != len(self.copies):
            raise ValueError("copies must be distinct env instances (the same object appears twice)")
        first = self.copies[0]
        self.agents = list(first.possible_agents)
        obs_space = first.observation_space(self.agents[0])
        act_space = first.action_space(self.agents[0])
        for j, env in enumerate(self.copies):
            if list(env.possible_agents) != self.agents:
                raise ValueError(f"copies[{j}].possible_agents {env.possible_agents} differ from "
                                 f"copies[0]'s {self.agents}")
            for agent in self.agents:
                if not (_spaces_equal(env.observation_space(agent), obs_space)
                        and _spaces_equal(env.action_space(agent), act_space)):
                    raise ValueError(f"copies[{j}] agent {agent!r} has spaces that differ from "
                                     f"copies[0] {self.agents[0]!r}'s; parameter sharing needs equal spaces")
        self.n_agents = len(self.agents)
        self.render_mode = None
        super().__init__(len(self.copies) * self.n_agents, obs_space, act_space)
        self._obs = np.zeros((self.num_envs,) + obs_space.shape, dtype=obs_space.dtype)
        self._actions: np.ndarray | None = None

    def _slots(self, c: int) -> slice:
        return slice(c * self.n_agents, (c + 1) * self.n_agents)

    def _reset_copy(self, c: int, seed: int | None, options: dict | None) -> list[dict]:
        obs, infos = self.copies[c].reset(seed=seed, options=options or None)
        for k, agent in enumerate(self.agents):
            self._obs[c * self.n_agents + k] = obs[agent]
        return [dict(infos.get(agent, {})) for agent in self.agents]

    def reset(self) -> np.ndarray:
        for c in range(len(self.copies)):
            seed = self._seeds[c * self.n_agents]
            infos = self._reset_copy(c, seed, self._options[c * self.n_agents])
            self.reset_infos[self._slots(c)] = infos
        self._reset_seeds()
        self._reset_options()
        return self._obs.copy()

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed copy ``c`` with ``seed + c`` at the next ``reset()``; returns the copies' seeds."""
        seeds = _copy_seeds(seed, len(self.copies))
        self._seeds = [s for s in seeds for _ in range(self.n_agents)]
        return seeds

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for c, env in enumerate(self.copies):
            live = list(env.agents)
            actions = {a: self._actions[c * self.n_agents + self.agents.index(a)] for a in live}
            obs, rew, term, trunc, info = env.step(actions)
            ended = any(term.get(a, False) or trunc.get(a, False) for a in live)
            for k, agent in enumerate(self.agents):
                i = c * self.n_agents + k
                if agent in obs:
                    self._obs[i] = obs[agent]
                rewards[i] = rew.get(agent, 0.0)
                infos[i] = dict(info.get(agent, {}))
                if ended:
                    terminated = bool(term.get(agent, False))
                    infos[i]["terminal_observation"] = self._obs[i].copy()
                    infos[i]["TimeLimit.truncated"] = not terminated
                    dones[i] = True
            if ended:
                self.reset_infos[self._slots(c)] = self._reset_copy(c, None, None)
        self._actions = None
        return self._obs.copy(), rewards, dones, infos

    def _members(self) -> list:
        return self.copies

    def _env_of(self, i: int) -> Any:
        return self.copies[i // self.n_agents]
