"""``vfl baselines-report``: the measurements behind ``docs/baselines.md``, printed as markdown tables
(:mod:`agents.paper.baseline_report`; about 8 minutes on 2 shared cores, ``--quick``: 2 seeds, 2 slots)."""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("baselines-report", help="the measurements behind docs/baselines.md",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="2 seeds, 2 slots")
    p.add_argument("--json", metavar="PATH", help="also write the tables as JSON")


def run(args) -> int:
    from agents.paper.baseline_report import report

    report(quick=args.quick, json_path=args.json)
    return 0
