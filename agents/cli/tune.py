"""``vfl tune``: choose a baseline's design settings by a reproducible search on the training distribution.

Cross-entropy search over the design weights (controller 2: LQR ``Q``/``R``, Kalman ``W``/``V``, leader
model, use of ``phi``; controller 1: navigation-function ``k1``, ``k2``, gains, feed-forward), scored
only on scenarios from ``agents.benchmark.distribution.sample_scenarios`` (never a held-out maneuver or slot).
The result (settings, seed, budget, score, the command) is written atomically as JSON, by default
``agents/pretrained/{observer,fl}-tuned.json``, which the ``observer-tuned`` and ``fl-tuned`` policies
load.  See ``agents/tuning/tune.py``.
"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    from agents.tuning.tune import TuneArgs

    d = TuneArgs()
    p = sub.add_parser("tune", help="tune a baseline's design on the training distribution",
                       description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--policy", choices=["observer", "fl"], default=d.policy, help="baseline to tune")
    p.add_argument("--seed", type=int, default=d.seed, help="search seed")
    p.add_argument("--budget", type=int, default=d.budget, help="env steps over all candidates")
    p.add_argument("--out", metavar="PATH", default=None,
                   help="JSON path (default: agents/pretrained/{policy}-tuned.json)")
    p.add_argument("--population", type=int, default=d.population, help="candidates per generation")
    p.add_argument("--elite", type=int, default=d.elite, help="candidates kept per generation")
    p.add_argument("--scenarios", type=int, default=d.scenarios, help="training scenarios per generation")
    p.add_argument("--validation", type=int, default=d.validation, help="scenarios for the final score")
    p.add_argument("--max-steps", type=int, default=None, help="episode length override (tests)")
    p.add_argument("--compensate", action="store_true",
                   help="tune the baseline told the env's nominal latency and actuator lag (the "
                        "observer-comp / fl-comp specs; default out "
                        "agents/pretrained/{policy}-comp-tuned.json)")
    p.add_argument("--gap", nargs="+", metavar="NAME=LOW:HIGH", default=None,
                   help="reality-gap env keywords drawn uniformly per scenario, as vfl train --gap")
    p.add_argument("--json", metavar="PATH", help="also write the result to PATH")
    p.add_argument("--no-progress", "--no-progress-bar", dest="no_progress", action="store_true",
                   help="no progress bar")


def run(args) -> int:
    from pathlib import Path

    from agents.cli.train import parse_gap
    from agents.common.paths import write_json
    from agents.tuning.tune import TuneArgs, main

    try:
        targs = TuneArgs(policy=args.policy, seed=args.seed, budget=args.budget, out=args.out or "",
                         population=args.population, elite=args.elite, scenarios=args.scenarios,
                         validation=args.validation, max_steps=args.max_steps, compensate=args.compensate,
                         gap=parse_gap(args.gap), progress=not args.no_progress)
        result = main(targs)
    except ValueError as exc:
        raise SystemExit(f"vfl tune: {exc}") from exc
    if args.json:
        write_json(Path(args.json), result, sort_keys=True)
    print(f"{targs.name}: score {result['score']:.4f} (default design {result['default_score']:.4f}) "
          f"after {result['env_steps']} env steps, {result['generations']} generations")
    return 0
