"""Throughput of the RLlib backend (env steps/s), the numbers in docs/rllib.md.

``vfl rllib-throughput env``: follower steps/s of the two multi-agent envs stepped
through the ``MultiAgentEnv`` API with random actions, no Ray (what an env runner's env costs).
``vfl rllib-throughput ppo --env-runners 0 1 2``: whole PPO iterations of
``vfl train --backend rllib`` (sampling and learning), per env-runner count; ``--address`` joins a
cluster.  Each setting is repeated ``--repeats`` times; the first iteration of each run (actor start,
compilation) is dropped and the median over the remaining iterations and repeats is reported.  The
machine may be shared: medians, not means.
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time

import numpy as np


def env_rate(kind: str, copies: int = 8, n_followers: int = 3, steps: int = 3000, seed: int = 0) -> float:
    """Follower steps/s of ``kind`` (``pettingzoo`` or ``vector``) over ``steps`` env steps."""
    from agents.training.rllib import env as renv

    config = renv.env_config(n_followers=n_followers, formation="chain", sensing="pose",
                             leader_velocity="hidden", copies=copies)
    env = renv.make_pettingzoo_env(config) if kind == "pettingzoo" else renv.make_vector_env(config)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    term, trunc = {}, {}
    followers = 0
    start = time.perf_counter()
    for _ in range(steps):  # act for the agents that are still live, as RLlib's env runner does
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in obs
                if not (term.get(a) or trunc.get(a))}
        obs, _, term, trunc, _ = env.step(acts)
        followers += len(acts)
        if term["__all__"] or trunc["__all__"]:
            (obs, _), term, trunc = env.reset(), {}, {}
    return followers / (time.perf_counter() - start)


def ppo_rows(runners: int, iterations: int, rllib_env: str, copies: int, envs_per_runner: int,
             address: str | None, seed: int) -> list[dict]:
    """Per-iteration rows of one short ``vfl train --backend rllib`` run (no evaluation)."""
    from agents.training.rllib import loopback_if_local

    loopback_if_local(address)
    import ray

    from agents.training.rllib.train import RLlibTrainArgs, main

    with tempfile.TemporaryDirectory(prefix="vfl-rllib-tp-") as tmp:
        args = RLlibTrainArgs(env_runners=runners, envs_per_runner=envs_per_runner, iterations=iterations,
                              rllib_env=rllib_env, copies=copies, address=address, seed=seed,
                              save_dir=tmp, eval_seeds=0, progress_bar=False)
        summary = main(args)
        rows = [json.loads(line) for line in open(f"{tmp}/progress.jsonl")]
    for row in rows:
        row.update(ray_nodes=summary["ray_nodes"], env_runner_nodes=summary["env_runner_nodes"])
    ray.shutdown()
    return rows


def _median(values):
    return round(statistics.median(values), 1) if values else None


def env_table(copies=(8,), steps: int = 3000, repeats: int = 5) -> list[dict]:
    """Print the env-alone table (the PettingZoo env, the vector env at each of ``copies``); its rows."""
    out = []
    settings = [("pettingzoo", 1)] + [("vector", c) for c in copies]
    rates = {s: [] for s in settings}
    for _ in range(repeats):  # interleaved, so that load from others hits every setting alike
        for kind, n in settings:
            rates[(kind, n)].append(env_rate(kind, n, steps=steps))
    print("| env | formations per env | follower steps/s (median) | min | max |")
    print("|---|---:|---:|---:|---:|")
    for (kind, n), r in rates.items():
        print(f"| {kind} | {n} | {_median(r):.0f} | {min(r):.0f} | {max(r):.0f} |")
        out.append({"env": kind, "copies": n, "follower_steps_per_s": r})
    return out


def ppo_table(env_runners=(0, 1, 2), envs_per_runner: int = 1, rllib_env: str = "pettingzoo",
              copies: int = 8, iterations: int = 4, repeats: int = 3,
              address: str | None = None) -> list[dict]:
    """Print the whole-PPO-iteration table, one row per env-runner count; its rows."""
    out = []
    print("| env runners | follower steps/s (median) | env steps/s | sample s/iter | learn s/iter | "
          "iterations | Ray nodes | nodes with runners |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for runners in env_runners:
        rows = []
        for rep in range(repeats):
            rows += ppo_rows(runners, iterations, rllib_env, copies, envs_per_runner, address, seed=rep)[1:]
        med = {k: _median([r[k] for r in rows]) for k in
               ("follower_steps_per_s", "env_steps_per_s", "sample_s", "learn_s")}
        print(f"| {runners} | {med['follower_steps_per_s']:.0f} | {med['env_steps_per_s']:.0f} | "
              f"{med['sample_s']:.2f} | {med['learn_s']:.2f} | {len(rows)} | {rows[0]['ray_nodes']} | "
              f"{max(r['env_runner_nodes'] for r in rows)} |", flush=True)
        out.append({"env_runners": runners, "median": med, "rows": rows})
    return out
