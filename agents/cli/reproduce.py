"""``vfl reproduce``: the paper's Sec. V experiment (Figs. 3 and 4) and its claims, measured.

The arguments; the work is :func:`agents.paper.reproduce.run` (Sec. V: :mod:`agents.paper.sec5`,
the claims: :mod:`agents.paper.claims`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from agents.paper.reproduce import PARTS
from agents.paper.sec5 import RUNS, START
from agents.paper.sec5_report import DEFAULT_OUT


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "reproduce",
        help="the paper's Sec. V experiment (Figs. 3-4) and its claims, measured",
        description="The paper's Sec. V experiment (Figs. 3 and 4): runs controller 1 (fl-full, "
        "fl-speed, fl-none) and controller 2 (observer) on the paper maneuver (30 s, unannounced "
        "turn on [10, 15) s) from one start; then measures the paper's claims (string stability, "
        "leader-to-formation stability, domain of attraction, sensitivity to pixel noise and "
        "sampling) with all four controllers. Writes figures, markdown pages and optionally JSON. "
        "The default run takes a few minutes; --quick runs small versions in seconds.",
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help="output directory for the PNGs, README.md and claims/ (default: ./reproduce; "
                        "make docs writes docs/reproduce)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the metrics as JSON to PATH")
    parser.add_argument("--only", nargs="+", choices=PARTS, default=None, metavar="PART",
                        help=f"run only these parts, of {', '.join(PARTS)} (default: all); README.md is "
                        "written when sec5 runs, claims/README.md when every claim does")
    parser.add_argument("--quick", action="store_true",
                        help="small versions of everything (few starts, short runs, coarse dt): for tests")
    parser.add_argument("--dt", type=float, default=None,
                        help="Sec. V control period in s (default: 0.01; 0.05 with --quick)")
    parser.add_argument("--seconds", type=float, default=None,
                        help="Sec. V simulated time in s (default: 30, the paper's run; 16 with --quick)")
    parser.add_argument("--start", type=float, nargs=3, default=START, metavar=("X1", "X2", "X3"),
                        help="initial relative state (m, m, rad) (default: 2.0 0.5 0.2)")
    parser.add_argument("--policies", nargs="+", default=list(RUNS), choices=list(RUNS),
                        help="which controllers to run (default: all four)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    parser.add_argument("--no-progress", "--no-progress-bar", dest="no_progress",
                        action="store_true", help="no progress bar")
    return parser


def run(args: argparse.Namespace) -> int:
    from agents.paper.reproduce import run as reproduce

    return reproduce(args)
