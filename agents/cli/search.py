"""``vfl search``: choose a learned follower's hyperparameters by an Optuna study on the training
distribution.

Each trial trains one run of ``--steps`` env steps with settings drawn by Optuna's TPE sampler and is
scored on the training-side validation set at its end (never a held-out maneuver or slot).  The study is
kept in ``OUT/study.db``: the same command resumes it.  ``OUT/best.yml`` is the hyperparameter file with
the best settings (``vfl train --hyperparams OUT/best.yml``).  See ``agents/training/search.py``.
"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    from agents.training.search import SPACES, SearchArgs

    d = SearchArgs()
    p = sub.add_parser("search", help="search a learned follower's hyperparameters (Optuna)",
                       description=__doc__, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--algo", choices=sorted(SPACES), default=d.algo, help="algorithm")
    p.add_argument("--trials", type=int, default=d.trials, help="trials in the study")
    p.add_argument("--steps", type=int, default=d.steps, help="env steps per trial (budget: trials x steps)")
    p.add_argument("--seed", type=int, default=d.seed, help="sampler seed, every trial's first training seed")
    p.add_argument("--seeds-per-trial", type=int, default=d.seeds_per_trial,
                   help="training seeds per trial (seed, seed+1, ...); the objective is their mean score")
    p.add_argument("--startup", type=int, default=d.startup, help="random trials before TPE")
    p.add_argument("--out", default=d.out, help="study folder (the same folder resumes the study)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs per trial (default: the file's)")
    p.add_argument("--val-episodes", type=int, default=d.val_episodes, help="validation scenarios")
    p.add_argument("--threads", type=int, default=d.threads, help="torch CPU threads")
    p.add_argument("--no-progress", dest="no_progress", action="store_true", help="no line per trial")
    p.add_argument("--report", metavar="OUT", default=None,
                   help="print the markdown table of the study in OUT and stop (no training)")


def run(args) -> int:
    import shlex
    import sys

    if args.report is not None:
        from agents.training.search import report

        try:
            sys.stdout.write(report(args.report))
        except ValueError as exc:
            raise SystemExit(f"vfl search: {exc}") from exc
        return 0
    from agents.cli.extras import require
    from agents.training.search import SearchArgs, main

    require("search", "optuna", "stable_baselines3", "torch")
    sargs = SearchArgs(algo=args.algo, trials=args.trials, steps=args.steps, seed=args.seed,
                       seeds_per_trial=args.seeds_per_trial,
                       startup=args.startup, out=args.out, n_envs=args.n_envs,
                       val_episodes=args.val_episodes, threads=args.threads, progress=not args.no_progress)
    try:
        summary = main(sargs, command=shlex.join(["vfl", *sys.argv[1:]]))
    except ValueError as exc:
        raise SystemExit(f"vfl search: {exc}") from exc
    best = summary["best"]
    print(f"{args.algo}: best of {summary['trials_done']} trials: trial {best['number']}, validation score "
          f"{best['score']:.4f}, lost {best['lost']}; {best['settings']}; "
          f"vfl train --algo {args.algo} --hyperparams {args.out}/best.yml")
    return 0
