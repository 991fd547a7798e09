"""Throughput of the env kinds, measured against each other in the same run.

Peers, all on the same config and random actions:

- ``single``: one ``gym.make`` env (with its default wrappers), stepped in a Python loop;
- ``sync``: Gymnasium's ``SyncVectorEnv`` over B single envs (a Python loop over envs per step);
- ``vector``: vfl_env's numpy-batched ``FollowTheLeaderVectorEnv`` over the same B envs;
- ``parallel``: the PettingZoo ParallelEnv with N followers (one call steps N agents).

Each is timed for a fixed number of env-steps (agent-steps for ``parallel``) after a warm-up; the
report gives steps per second and the ratio of each to ``sync`` (the usual way to batch envs).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

import vfl_env
from vfl_env.envs.vector import FollowTheLeaderVectorEnv

ENV_ID = "vfl_env/FollowTheLeader-v0"


@dataclass
class BenchRow:
    name: str
    batch: int
    steps: int
    seconds: float

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds

    def as_dict(self) -> dict:
        return {**asdict(self), "steps_per_second": self.steps_per_second}


def _time(step, n_calls: int, warmup: int = 20) -> float:
    for _ in range(warmup):
        step()
    start = time.perf_counter()
    for _ in range(n_calls):
        step()
    return time.perf_counter() - start


def run_bench(num_envs: int = 64, n_followers: int = 8, steps: int = 20000, seed: int = 0,
              progress: bool = False, **config) -> list[BenchRow]:
    """Time every peer for about ``steps`` env-steps; returns one :class:`BenchRow` each."""
    from tqdm import tqdm

    rng = np.random.default_rng(seed)
    rows: list[BenchRow] = []
    bar = tqdm(total=4, desc="bench", unit="peer", disable=not progress)

    def add(row: BenchRow) -> None:
        rows.append(row)
        bar.update(1)

    env = gym.make(ENV_ID, **config)
    env.reset(seed=seed)
    act = rng.uniform(-1, 1, 2).astype(np.float32)

    def single_step():
        if env.step(act)[2:4] != (False, False):
            env.reset()

    add(BenchRow("single", 1, steps, _time(single_step, steps)))

    calls = max(1, steps // num_envs)
    acts = rng.uniform(-1, 1, (num_envs, 2)).astype(np.float32)
    sync = gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID, **config)] * num_envs)
    sync.reset(seed=seed)
    add(BenchRow("sync", num_envs, calls * num_envs, _time(lambda: sync.step(acts), calls)))

    vec = FollowTheLeaderVectorEnv(num_envs=num_envs, **config)
    vec.reset(seed=seed)
    add(BenchRow("vector", num_envs, calls * num_envs, _time(lambda: vec.step(acts), calls)))

    par = vfl_env.formation_v0.parallel_env(n_followers=n_followers, **config)
    par.reset(seed=seed)
    pacts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in par.possible_agents}

    def par_step():
        if not par.agents:
            par.reset()
        par.step({a: pacts[a] for a in par.agents})

    pcalls = max(1, steps // n_followers)
    add(BenchRow("parallel", n_followers, pcalls * n_followers, _time(par_step, pcalls)))
    bar.close()
    return rows


def markdown(rows: list[BenchRow]) -> str:
    base = next(r for r in rows if r.name == "sync").steps_per_second
    lines = ["| env kind | batch | steps/s | vs sync |", "|---|---:|---:|---:|"]
    for r in rows:
        rate = r.steps_per_second
        lines.append(f"| {r.name} | {r.batch} | {rate:,.0f} | {rate / base:.2f}x |")
    return "\n".join(lines)
