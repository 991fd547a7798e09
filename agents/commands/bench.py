"""``vfl bench``: steps per second of the env kinds, as ratios against SyncVectorEnv.

Every peer runs the same config with random actions: pixel noise ``--noise-std``, 5 % marker
dropout (so the sensing path is fully exercised), ``r_max = 40`` and no time limit (so that random
actions rarely end an episode and resets do not dominate).  See ``agents/bench.py``.
"""

from __future__ import annotations

import argparse
import json


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="throughput of the single, vector and multi-agent envs",
                       description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--num-envs", type=int, default=64, help="B for the vector envs")
    p.add_argument("--n-followers", type=int, default=8, help="N for the PettingZoo env")
    p.add_argument("--steps", type=int, default=20000, help="env-steps timed per peer")
    p.add_argument("--noise-std", type=float, default=1.0, help="pixel noise (exercises sensing)")
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    p.add_argument("--no-progress", "--no-progress-bar", dest="no_progress", action="store_true",
                   help="no progress bar")


def run(args) -> int:
    from agents.bench import markdown, run_bench

    for name in ("num_envs", "n_followers", "steps"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    rows = run_bench(num_envs=args.num_envs, n_followers=args.n_followers, steps=args.steps,
                     progress=not args.no_progress, noise_std=args.noise_std, dropout=0.05,
                     r_max=40.0, max_steps=10**6)
    print(markdown(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump([r.as_dict() for r in rows], f, indent=2)
    return 0
