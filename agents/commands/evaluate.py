"""``vfl evaluate``: policies x maneuvers x noise levels x seeds, with common random numbers.

Every policy meets the same leader trajectory, start and pixel-noise sequence.  Defaults: the
shipped learned follower and the paper's controllers (fl-full, which needs the leader's velocity,
as a reference row; fl-speed, fl-none and the observer see only the camera), on the paper's
maneuver and the held-out ones, 5 seeds, noise-free and with 1 px of pixel noise.

Policies: pretrained, fl-full, fl-speed, fl-none, observer, random, sb3:PATH (a ``vfl train``
run directory or model zip).  Maneuvers: paper, straight, circle, weave, figure_eight, stop_and_go,
random, or module:function for your own ``t -> (v, w)``.

Prints markdown tables; --csv, --json and --out (PNG plots) save the results.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub) -> None:
    from agents.evaluate import DEFAULT_MANEUVERS, DEFAULT_NOISE, DEFAULT_POLICIES, DEFAULT_SEEDS

    p = sub.add_parser("evaluate", help="benchmark policies on maneuvers x seeds (common random numbers)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES), metavar="SPEC",
                   help="policy specs (default: %(default)s)")
    p.add_argument("--maneuvers", nargs="+", default=list(DEFAULT_MANEUVERS), metavar="NAME",
                   help="maneuver names or module:function (default: %(default)s)")
    p.add_argument("--seeds", type=int, default=len(DEFAULT_SEEDS),
                   help="number of seeds 0..N-1 (default %(default)s)")
    p.add_argument("--seed-offset", type=int, default=0, help="first seed (default %(default)s)")
    p.add_argument("--noise", nargs="+", type=float, default=list(DEFAULT_NOISE), metavar="PX",
                   help="pixel noise levels (default: %(default)s)")
    p.add_argument("--n-followers", type=int, default=1, help="followers (default %(default)s)")
    p.add_argument("--formation", choices=("chain", "wedge"), default="chain",
                   help="formation for --n-followers > 1 (default %(default)s)")
    p.add_argument("--start", choices=("random", "slot"), default="random",
                   help="seeded random start, or exactly at the slot (default %(default)s)")
    p.add_argument("--dt", type=float, default=None, help="control period in s (default: the env's 0.05)")
    p.add_argument("--max-steps", type=int, default=None, help="episode length (default: 30 s)")
    p.add_argument("--dropout", type=float, default=None, help="marker dropout probability")
    p.add_argument("--csv", metavar="PATH", help="write one row per episode and follower as CSV")
    p.add_argument("--summary-csv", metavar="PATH", help="write the summary table as CSV")
    p.add_argument("--json", metavar="PATH", help="write everything as JSON")
    p.add_argument("--out", metavar="DIR", help="write PNG plots (error vs time, paths) here")
    p.add_argument("--no-progress-bar", "--no-progress", dest="no_progress_bar",
                   action="store_true", help="no progress bar")


def run(args) -> int:
    from agents.evaluate import run as run_eval

    if args.seeds < 1:
        raise SystemExit(f"--seeds must be >= 1, got {args.seeds}")
    if args.n_followers < 1:
        raise SystemExit(f"--n-followers must be >= 1, got {args.n_followers}")
    config = {k: v for k, v in (("dt", args.dt), ("max_steps", args.max_steps), ("dropout", args.dropout))
              if v is not None}
    try:
        seeds = range(args.seed_offset, args.seed_offset + args.seeds)
        bench = run_eval(args.policies, args.maneuvers, seeds, args.noise, n_followers=args.n_followers,
                         formation=args.formation, start=args.start,
                         progress=not args.no_progress_bar, **config)
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    sys.stdout.write(bench.markdown())
    if args.csv:
        bench.write_csv(args.csv)
    if args.summary_csv:
        bench.write_csv(args.summary_csv, summary=True)
    if args.json:
        bench.write_json(args.json)
    if args.out:
        for path in bench.plot(args.out):
            print(f"wrote {path}", file=sys.stderr)
    return 0
