"""The vfl formations as RLlib multi-agent envs, registered so that remote env runners find them.

:func:`register` (called by the training code on the driver; RLlib ships the registry to every env
runner, local or remote) registers two names with ``ray.tune.registry.register_env``:

- :data:`PETTINGZOO_ENV` (``"vfl_formation"``): :class:`FormationPettingZooEnv`, RLlib's
  ``ParallelPettingZooEnv`` over one ``formation_v1.parallel_env``;
- :data:`VECTOR_ENV` (``"vfl_formation_vector"``): :class:`FormationVectorMultiAgentEnv`, B
  formations of one :class:`vfl_env.FormationVectorEnv` batch as one multi-agent env (when that
  class exists in the installed ``vfl_env``).

Both creators import ``vfl_env`` themselves, so a runner process that has never imported it (a
remote runner on another machine) builds the env from the registered name alone.  The single env
needs no registration: ``"vfl_env:vfl_env/FollowTheLeader-v1"`` makes Gymnasium import ``vfl_env``
first (a bare ``"vfl_env/FollowTheLeader-v1"`` fails there with ``NamespaceNotFound``).

The training distribution is that of the SB3 backend's formation recipe (``vfl train --env formation``,
:func:`agents.training.build.formation_scenarios`): :data:`SCENARIOS` scenarios of
:func:`agents.benchmark.distribution.sample_scenarios`, draw 0 of the run's seed (``env_config``'s
``scenario_seed``, :func:`agents.training.scenario_env.draw_seed`), each with its leader, a slot for
every link, ``dt``, pixel noise and dropout, and each checked by
:func:`~agents.benchmark.distribution.check_training` (so no held-out maneuver or slot is trained on;
before, every link sat at the formation's default slot, the paper's, which is held out).  Every env holds
one formation env per scenario and plays them in turn, one episode each: episode e of env j (runner ``w``,
its k-th env, ``j = (w - 1) * K + k`` for K envs per runner; ``w = 0``, the driver's own runner, counts
as 1) uses scenario ``(j + e) mod SCENARIOS``, so any number of runners and envs sees every one.  A
seeded ``reset(seed=s)`` seeds scenario g's env with ``s + 100003 g``.
"""

from __future__ import annotations

import itertools
from typing import Any

__all__ = ["PETTINGZOO_ENV", "VECTOR_ENV", "SINGLE_ENV", "ENV_KINDS", "SCENARIOS", "register", "env_config",
           "training_groups",
           "make_pettingzoo_env", "make_vector_env", "vector_env_available", "FormationPettingZooEnv"]

PETTINGZOO_ENV = "vfl_formation"
VECTOR_ENV = "vfl_formation_vector"
#: the single-follower env by id, in the form remote runners can resolve
SINGLE_ENV = "vfl_env:vfl_env/FollowTheLeader-v1"
#: ``--rllib-env`` choices -> registered name
ENV_KINDS = {"pettingzoo": PETTINGZOO_ENV, "vector": VECTOR_ENV}
#: training scenarios per env: as many as ``ppo.yml``'s formation entry trains on (16 copies, one
#: scenario each), so that a seed gives the SB3 formation run's scenarios
SCENARIOS = 16

#: envs made so far in this process (the k of the module docstring)
_made = itertools.count()


def env_config(*, n_followers: int, formation: str, sensing: str, leader_velocity: str,
               envs_per_runner: int = 1, copies: int = 1, train: bool = True, seed: int = 0,
               **extra: Any) -> dict:
    """The ``env_config`` dict the creators read (plain values only: it travels to remote runners);
    ``seed``: the run's training seed, whose draw 0 picks the training scenarios."""
    from agents.training.scenario_env import draw_seed

    return {"n_followers": int(n_followers), "formation": formation, "sensing": sensing,
            "leader_velocity": leader_velocity, "envs_per_runner": int(envs_per_runner),
            "copies": int(copies), "train": bool(train), "scenario_seed": draw_seed(int(seed), 0), **extra}


def _env_index(env_ctx: Any) -> int:
    """The j of the module docstring for the next env this process makes."""
    worker = max(int(getattr(env_ctx, "worker_index", 0) or 0), 1)
    per = max(int(env_ctx.get("envs_per_runner", 1)), 1)
    return (worker - 1) * per + next(_made) % per


def _base_kwargs(env_ctx: Any) -> dict[str, Any]:
    keys = ("n_followers", "formation", "sensing", "leader_velocity")
    kwargs = {k: env_ctx[k] for k in keys}
    kwargs.update(env_ctx.get("config", {}) or {})
    return kwargs


def training_groups(scenario_seed: int, n_followers: int = 3,
                    formation: Any = "chain") -> list[dict[str, Any]]:
    """The env keywords of the :data:`SCENARIOS` training scenarios drawn with ``scenario_seed`` for that
    formation (the module docstring; :func:`agents.training.build.formation_configs`: the slot spread
    over the formation, each config checked by :func:`~agents.benchmark.distribution.check_training`)."""
    from agents.training.build import formation_configs

    return formation_configs(SCENARIOS, int(scenario_seed), n_followers=n_followers, formation=formation)


def _groups(env_ctx: Any) -> list[dict[str, Any]]:
    """Per training scenario, the env keywords it sets (one empty dict when ``train`` is off)."""
    from agents.training.scenario_env import draw_seed

    if not env_ctx.get("train", True):
        return [{}]
    return training_groups(env_ctx.get("scenario_seed", draw_seed(0, 0)), env_ctx["n_followers"],
                           env_ctx["formation"])


def _seed_groups(envs: list, seed: int | None) -> None:
    from agents.training.rllib.vector_env import GROUP_SEED_STRIDE

    if seed is not None:
        for g, env in enumerate(envs):
            env.reset(seed=int(seed) + GROUP_SEED_STRIDE * g)


def _pettingzoo_base():
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv


class FormationPettingZooEnv(_pettingzoo_base()):
    """RLlib's ``ParallelPettingZooEnv`` with the episode end taken from the env's live agents, over
    one or more ParallelEnvs with the same spaces, played in turn, one episode each.

    The stock wrapper sets ``terminateds["__all__"]`` only when every agent of the step terminated
    and ``truncateds["__all__"]`` only when every one was truncated; a last step in which one
    follower collides while the others reach the time limit sets neither, and the episode would go
    on with no agent left.  Here ``"__all__"`` is True in both dicts' sense as soon as
    ``par_env.agents`` is empty (terminated if any agent of that step terminated, else truncated).
    """

    def __init__(self, env: Any, *more: Any, offset: int = 0):
        super().__init__(env)
        self.envs = [env, *more]
        self._next = int(offset)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """The next group's env (see the module docstring), reset."""
        _seed_groups(self.envs, seed)
        self.par_env = self.envs[self._next % len(self.envs)]
        self._next += 1
        obs, info = self.par_env.reset(seed=seed if len(self.envs) == 1 else None, options=options)
        return obs, info or {}

    def step(self, action_dict):
        obs, rewards, terminateds, truncateds, infos = self.par_env.step(action_dict)
        over = not self.par_env.agents
        any_term = any(terminateds.values())
        terminateds["__all__"] = over and any_term
        truncateds["__all__"] = over and not any_term
        return obs, rewards, terminateds, truncateds, infos

    def render(self):
        # the stock wrapper calls render(mode); PettingZoo's render takes no argument
        return self.par_env.render()


def make_pettingzoo_env(env_ctx: Any) -> FormationPettingZooEnv:
    """Creator of :data:`PETTINGZOO_ENV`: one formation per training group, played in turn."""
    from vfl_env import formation_v1

    base = _base_kwargs(env_ctx)
    envs = [formation_v1.parallel_env(**{**base, **group}) for group in _groups(env_ctx)]
    return FormationPettingZooEnv(*envs, offset=_env_index(env_ctx))


def vector_env_available() -> bool:
    """Whether the installed ``vfl_env`` has ``FormationVectorEnv``."""
    import vfl_env

    return hasattr(vfl_env, "FormationVectorEnv")


def make_vector_env(env_ctx: Any):
    """Creator of :data:`VECTOR_ENV`: ``copies`` formations in one batch, one training group per episode."""
    from agents.training.rllib.vector_env import FormationVectorMultiAgentEnv

    return FormationVectorMultiAgentEnv(int(env_ctx.get("copies", 1)), groups=_groups(env_ctx),
                                        offset=_env_index(env_ctx), **_base_kwargs(env_ctx))


def register() -> None:
    """Register :data:`PETTINGZOO_ENV` and :data:`VECTOR_ENV` with Ray Tune's registry (after ``ray.init``).

    Ray keys the registry by the id of the first job that used it in this process; a later job of
    the same process (``ray.shutdown()`` then ``ray.init(address=...)`` to a running cluster) would
    write under the old id, and its env runners, which look under the new one, would not find the
    envs.  So the cached id is dropped first.
    """
    from ray.tune import registry
    from ray.tune.registry import register_env

    if hasattr(registry._global_registry, "_prefix"):  # Ray 2.58-2.61: the cached job id
        registry._global_registry._prefix = None
    register_env(PETTINGZOO_ENV, make_pettingzoo_env)
    register_env(VECTOR_ENV, make_vector_env)
