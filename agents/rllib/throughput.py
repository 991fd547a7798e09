"""Throughput of the RLlib backend (env steps/s), the numbers in docs/rllib.md.

``python -m agents.rllib.throughput env``: follower steps/s of the two multi-agent envs stepped
through the ``MultiAgentEnv`` API with random actions, no Ray (what an env runner's env costs).
``python -m agents.rllib.throughput ppo --env-runners 0 1 2``: whole PPO iterations of
``vfl train --backend rllib`` (sampling and learning), per env-runner count; ``--address`` joins a
cluster.  Each setting is repeated ``--repeats`` times; the first iteration of each run (actor start,
compilation) is dropped and the median over the remaining iterations and repeats is reported.  The
machine may be shared: medians, not means.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import numpy as np


def env_rate(kind: str, copies: int = 8, n_followers: int = 3, steps: int = 3000, seed: int = 0) -> float:
    """Follower steps/s of ``kind`` (``pettingzoo`` or ``vector``) over ``steps`` env steps."""
    from agents.rllib import env as renv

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
    from agents.rllib import loopback_if_local

    loopback_if_local(address)
    import ray

    from agents.rllib.train import RLlibTrainArgs, main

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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.rllib.throughput", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    e = sub.add_parser("env", help="the envs alone, no Ray")
    e.add_argument("--copies", type=int, nargs="+", default=[8])
    e.add_argument("--steps", type=int, default=3000)
    e.add_argument("--repeats", type=int, default=5)
    q = sub.add_parser("ppo", help="whole PPO iterations per env-runner count")
    q.add_argument("--env-runners", type=int, nargs="+", default=[0, 1, 2])
    q.add_argument("--envs-per-runner", type=int, default=1)
    q.add_argument("--rllib-env", choices=("pettingzoo", "vector"), default="pettingzoo")
    q.add_argument("--copies", type=int, default=8)
    q.add_argument("--iterations", type=int, default=4)
    q.add_argument("--repeats", type=int, default=3)
    q.add_argument("--address", default=None)
    for s in (e, q):
        s.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = p.parse_args(argv)
    out = []
    if args.what == "env":
        settings = [("pettingzoo", 1)] + [("vector", c) for c in args.copies]
        rates = {s: [] for s in settings}
        for _ in range(args.repeats):  # interleaved, so that load from others hits every setting alike
            for kind, copies in settings:
                rates[(kind, copies)].append(env_rate(kind, copies, steps=args.steps))
        print("| env | formations per env | follower steps/s (median) | min | max |")
        print("|---|---:|---:|---:|---:|")
        for (kind, copies), r in rates.items():
            print(f"| {kind} | {copies} | {_median(r):.0f} | {min(r):.0f} | {max(r):.0f} |")
            out.append({"env": kind, "copies": copies, "follower_steps_per_s": r})
    else:
        print("| env runners | follower steps/s (median) | env steps/s | sample s/iter | learn s/iter | "
              "iterations | Ray nodes | nodes with runners |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|")
        for runners in args.env_runners:
            rows = []
            for rep in range(args.repeats):
                rows += ppo_rows(runners, args.iterations, args.rllib_env, args.copies,
                                 args.envs_per_runner, args.address, seed=rep)[1:]
            med = {k: _median([r[k] for r in rows]) for k in
                   ("follower_steps_per_s", "env_steps_per_s", "sample_s", "learn_s")}
            print(f"| {runners} | {med['follower_steps_per_s']:.0f} | {med['env_steps_per_s']:.0f} | "
                  f"{med['sample_s']:.2f} | {med['learn_s']:.2f} | {len(rows)} | {rows[0]['ray_nodes']} | "
                  f"{max(r['env_runner_nodes'] for r in rows)} |", flush=True)
            out.append({"env_runners": runners, "median": med, "rows": rows})
    if args.json:
        from agents.rllib.train import _write_text

        _write_text(__import__("pathlib").Path(args.json), json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
