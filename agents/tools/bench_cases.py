"""The cases ``vfl bench`` times (:mod:`agents.tools.bench`): for each of our env kinds and each peer, a
builder that makes the env, resets it with a seed and returns its step function (one env call with
an action from a fixed bank of random actions; it returns the agent-steps the call made).

The peers are built only when their package is installed (:func:`peer_available`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["Step", "ENV_ID", "BANK", "PEERS", "PEER_MODULES", "peer_available", "torch_threads", "env_config",
           "ours_single", "ours_pettingzoo", "ours_vector", "ours_formation_vector", "peer_pendulum",
           "peer_cartpole", "peer_mpe2", "peer_vmas"]

ENV_ID = "vfl_env/FollowTheLeader-v1"
PEERS = ("pendulum", "cartpole", "mpe2", "vmas")
BANK = 16  # distinct random actions cycled through (drawn once, so drawing them is not timed)

Step = Callable[[], int]  # one env call; returns the agent-steps it made


# ------------------------------------------------------------------------------------ our cases
def env_config(noise_std: float, dropout: float) -> dict[str, Any]:
    return {"noise_std": noise_std, "dropout": dropout}


def ours_single(config: dict[str, Any], seed: int) -> Step:
    import gymnasium as gym

    import vfl_env  # noqa: F401  (registers the id)

    env = gym.make(ENV_ID, **config).unwrapped
    env.reset(seed=seed)
    return _raw_steps(env, np.random.default_rng(seed).uniform(-1, 1, (BANK, 2)).astype(np.float32))


def _raw_steps(env: Any, bank: np.ndarray) -> Step:
    """A raw Gymnasium env stepped with actions from ``bank``, reset when an episode ends."""
    i = 0

    def step() -> int:
        nonlocal i
        i += 1
        _, _, terminated, truncated, _ = env.step(bank[i % BANK])
        if terminated or truncated:
            env.reset()
        return 1

    return step


def _parallel_steps(env: Any, bank: np.ndarray) -> Step:
    """A PettingZoo ParallelEnv stepped with actions from ``bank`` (agent k's in column k); it
    resets when no agent is left and returns the agent-steps taken (ours and mpe2 alike)."""
    names = {a: k for k, a in enumerate(env.possible_agents)}
    i = 0

    def step() -> int:
        nonlocal i
        if not env.agents:
            env.reset()
        i += 1
        acts = bank[i % BANK]
        live = len(env.agents)
        env.step({a: acts[names[a]] for a in env.agents})
        return live

    return step


def ours_pettingzoo(n: int, config: dict[str, Any], seed: int) -> Step:
    from vfl_env import formation_v1

    env = formation_v1.parallel_env(n_followers=n, **config)
    env.reset(seed=seed)
    bank = np.random.default_rng(seed).uniform(-1, 1, (BANK, n, 2)).astype(np.float32)
    return _parallel_steps(env, bank)


def ours_vector(b: int, config: dict[str, Any], seed: int) -> Step:
    from vfl_env import FollowTheLeaderVectorEnv

    env = FollowTheLeaderVectorEnv(num_envs=b, **config)
    env.reset(seed=seed)
    bank = np.random.default_rng(seed).uniform(-1, 1, (BANK, b, 2)).astype(np.float32)
    return _batched(env, bank, b)


def ours_formation_vector(b: int, n: int, config: dict[str, Any], seed: int) -> Step:
    from vfl_env import FormationVectorEnv

    env = FormationVectorEnv(num_envs=b, n_followers=n, **config)
    env.reset(seed=seed)
    bank = np.random.default_rng(seed).uniform(-1, 1, (BANK, b, n, 2)).astype(np.float32)
    return _batched(env, bank, b * n)


def _batched(env, bank: np.ndarray, per_call: int) -> Step:
    i = 0

    def step() -> int:
        nonlocal i
        i += 1
        env.step(bank[i % BANK])
        return per_call

    return step


# ------------------------------------------------------------------------------------- peers
def peer_pendulum(seed: int) -> Step:
    import gymnasium as gym

    env = gym.make("Pendulum-v1").unwrapped  # the raw env never ends (its 200-step limit is a wrapper)
    env.reset(seed=seed)
    return _raw_steps(env, np.random.default_rng(seed).uniform(-2, 2, (BANK, 1)).astype(np.float32))


def peer_cartpole(b: int, seed: int) -> Step:
    import gymnasium as gym

    env = gym.make_vec("CartPole-v1", num_envs=b, vectorization_mode="vector_entry_point")
    env.reset(seed=seed)
    bank = np.random.default_rng(seed).integers(0, 2, (BANK, b))
    return _batched(env, bank, b)


def peer_mpe2(seed: int) -> Step:
    from mpe2 import simple_spread_v4

    env = simple_spread_v4.parallel_env(N=3, continuous_actions=True)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    space = env.action_space(env.possible_agents[0])
    bank = rng.uniform(space.low, space.high, (BANK, 3) + space.shape).astype(np.float32)
    return _parallel_steps(env, bank)


def peer_vmas(b: int, n: int, seed: int) -> Step:
    import torch
    import vmas

    with torch_threads(1):
        env = vmas.make_env("navigation", num_envs=b, device="cpu", continuous_actions=True, seed=seed,
                            n_agents=n)
        env.reset()
        gen = torch.Generator().manual_seed(seed)
        bank = [[torch.rand((b, 2), generator=gen) * 2 - 1 for _ in range(n)] for _ in range(BANK)]
    i = 0

    def step() -> int:
        nonlocal i
        i += 1
        with torch_threads(1):
            _, _, dones, _ = env.step(bank[i % BANK])
            if dones.any():  # navigation ends when every agent is on its goal (rare under random actions)
                for j in torch.nonzero(dones).flatten().tolist():
                    env.reset_at(j)
        return b * n

    return step


class torch_threads:
    """``torch.set_num_threads(k)`` inside the block, restored after."""

    def __init__(self, k: int):
        self.k = k

    def __enter__(self):
        import torch

        self.old = torch.get_num_threads()
        torch.set_num_threads(self.k)

    def __exit__(self, *exc):
        import torch

        torch.set_num_threads(self.old)


PEER_MODULES = {"pendulum": "gymnasium", "cartpole": "gymnasium", "mpe2": "mpe2", "vmas": "vmas"}


def peer_available(name: str) -> bool:
    """Whether the package a peer needs imports."""
    import importlib.util

    module = PEER_MODULES[name]
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False
