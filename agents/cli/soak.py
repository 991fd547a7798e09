"""``vfl soak``: many env steps over mixed maneuvers, noise, dropout, starts and both paper controllers,
checking every step (:mod:`agents.tools.soak`); writes ``soak.json`` and ``soak.png``, exits 1 if a
check failed."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("soak", help="soak test: many checked env steps over mixed settings",
                       description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--steps", type=int, default=1_000_000, help="env steps to run (at least)")
    p.add_argument("--out", default="docs/soak", help="folder for soak.json and soak.png")
    p.add_argument("--num-envs", type=int, default=32, help="envs per batch")
    p.add_argument("--chunk", type=int, default=250, help="batched steps per setting")
    p.add_argument("--seed", type=int, default=0, help="seed of the settings and the envs")
    p.add_argument("--replot", action="store_true", help="only redraw soak.png from --out's soak.json")


def run(args) -> int:
    import json
    from pathlib import Path

    from agents.tools import soak

    out = Path(args.out)
    if args.replot:
        return 0 if soak.replot(out)["ok"] else 1
    if args.seed < 0:
        raise SystemExit(f"vfl soak: --seed must be >= 0, got {args.seed}")
    if out.exists() and not out.is_dir():
        raise SystemExit(f"vfl soak: --out {args.out!r} is a file, not a folder")
    try:
        summary = soak.run_soak(args.steps, out, args.num_envs, args.chunk, args.seed)
    except ValueError as exc:
        raise SystemExit(f"vfl soak: {exc}") from exc
    keys = ("env_steps", "follower_steps", "wall_s", "max_drift", "max_abs_obs", "max_obs_over_bound",
            "nonfinite_steps", "out_of_bounds_steps", "bad_controller_steps", "longest_dropout_streak", "ok")
    print(json.dumps({k: summary[k] for k in keys} | {"ends": summary["ends"]}, indent=1))
    return 0 if summary["ok"] else 1
