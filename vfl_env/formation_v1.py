"""``formation_v1``: N followers in a formation behind a leader (PettingZoo).

>>> from vfl_env import formation_v1
>>> env = formation_v1.parallel_env(n_followers=3, formation="chain")
>>> observations, infos = env.reset(seed=0)
>>> env.agents
['follower_0', 'follower_1', 'follower_2']
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils import wrappers

from vfl_env.envs.formation import FormationParallelEnv, checked_aec

__all__ = ["parallel_env", "env", "raw_env", "FormationParallelEnv"]


def parallel_env(n_followers: int = 3, **config: Any) -> FormationParallelEnv:
    """The ParallelEnv; keywords as :class:`vfl_env.sim.WorldConfig`, plus ``max_cycles``."""
    return FormationParallelEnv(n_followers=n_followers, **config)


def raw_env(n_followers: int = 3, **config: Any):
    """The AEC env (``parallel_to_aec``, each action checked at its own agent's step), without
    PettingZoo's order-enforcing wrapper."""
    return checked_aec(parallel_env(n_followers=n_followers, **config))


def env(n_followers: int = 3, **config: Any):
    """The AEC env (``parallel_to_aec`` of :func:`parallel_env`, order enforcing)."""
    return wrappers.OrderEnforcingWrapper(raw_env(n_followers=n_followers, **config))
