"""``vfl reproduce``: the paper's Sec. V experiment (Figs. 3 and 4) and its claims, measured, written.

By default it runs everything: Sec. V (:mod:`agents.paper.sec5`) and the four claims of
:mod:`agents.paper.claims` (string stability, leader-to-formation stability, domain of attraction,
sensitivity to noise and sampling), in a few minutes.  ``--only PART ...`` runs a subset (``sec5``,
``string``, ``lfs``, ``attraction``, ``sensitivity``); ``--quick`` runs small versions of all of them
(seconds; for tests), which is not what the committed pages show.

Writes to ``--out`` (default ``./reproduce``; ``make docs`` passes ``--out docs/reproduce``):
``fig3_errors.png`` (image-plane error of every controller, and controller 1's separation and bearing
errors), ``fig4_trajectories.png`` (world paths of the leader and each follower), ``README.md``
(setup, the metrics table, see :mod:`agents.benchmark.metrics`, and every claim next to its measured
numbers), ``claims/`` (one page per claim with its settings, tables and figures, and
``claims/README.md``) and, with ``--json PATH``, the numbers as JSON.  ``--dt``, ``--seconds``,
``--start`` and ``--policies`` set the Sec. V run only; the claims' settings are documented on their
pages (``agents/paper/claims/*.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

from agents.common.paths import check_distinct, check_output_dir, check_output_file, write_text
from agents.paper.sec5 import SEC5_DEFAULTS, metrics_of, simulate

__all__ = ["PARTS", "run"]

#: what ``--only`` can choose: the Sec. V run and the claims of ``agents.paper.claims``
PARTS = ("sec5", "string", "lfs", "attraction", "sensitivity")


def _check(args: argparse.Namespace) -> None:
    """Defaults for ``--dt`` / ``--seconds`` and every check that needs no run (``SystemExit``)."""
    default_dt, default_seconds = SEC5_DEFAULTS[bool(args.quick)]
    args.dt = default_dt if args.dt is None else args.dt
    args.seconds = default_seconds if args.seconds is None else args.seconds
    if not (math.isfinite(args.dt) and args.dt > 0):
        raise SystemExit(f"vfl reproduce: --dt must be > 0, got {args.dt}")
    if not (math.isfinite(args.seconds) and args.seconds >= args.dt):
        raise SystemExit(f"vfl reproduce: --seconds must be >= --dt, got {args.seconds}")
    try:  # before any work: a bad path would otherwise fail only after the whole run
        check_output_dir("--out", args.out)
        check_output_file("--json", args.json)
        check_distinct({"--out": args.out, "--json": args.json})
    except ValueError as exc:
        raise SystemExit(f"vfl reproduce: {exc}") from exc


def _sec5(args: argparse.Namespace, plots: bool) -> dict[str, dict[str, Any]] | None:
    """The Sec. V runs, their metrics and figures; None after a bad ``--start`` or ``--dt`` (said)."""
    from tqdm import tqdm

    from agents.paper.sec5_plots import plot_errors, plot_trajectories

    steps = max(1, round(args.seconds / args.dt))
    specs = list(dict.fromkeys(args.policies))
    with tqdm(total=steps * len(specs), desc="vfl reproduce: Sec. V", unit="step",
              disable=args.no_progress) as bar:
        bar.set_postfix_str(", ".join(specs))
        try:
            traces = simulate(specs, args.dt, args.seconds, tuple(args.start), bar)
        except ValueError as exc:  # a bad --start or --dt, said by the env or a policy
            print(f"vfl reproduce: Sec. V: {exc}", file=sys.stderr)
            return None
    results = {spec: metrics_of(tr, args.seconds) for spec, tr in traces.items()}
    if plots:
        plot_errors(traces, args.out / "fig3_errors.png")
        plot_trajectories(traces, args.out / "fig4_trajectories.png")
    return results


def run(args: argparse.Namespace) -> int:
    """``vfl reproduce`` with its parsed arguments (:mod:`agents.cli.reproduce`); the exit code."""
    from agents.paper.sec5_report import markdown, payload, summary_lines

    _check(args)
    parts = list(dict.fromkeys(args.only or PARTS))
    claims = [p for p in parts if p != "sec5"]
    plots = not args.no_plots
    args.out.mkdir(parents=True, exist_ok=True)
    tic = time.perf_counter()
    elapsed: dict[str, float] = {}
    results: dict[str, dict[str, Any]] | None = None
    if "sec5" in parts:
        results = _sec5(args, plots)
        if results is None:
            return 2
        elapsed["sec5"] = time.perf_counter() - tic
    claim_results: dict[str, dict[str, Any]] = {}
    if claims:
        from agents.paper.claims import run_claims

        claim_results = run_claims(args.out / "claims", claims, quick=args.quick,
                                   progress=not args.no_progress, plots=plots)
        elapsed.update({c: r["elapsed_s"] for c, r in claim_results.items()})
    if results is not None:
        write_text(args.out / "README.md", markdown(results, args, plots, claim_results))
    elapsed["total"] = time.perf_counter() - tic
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        document = payload(results, claim_results, args, parts, plots, elapsed)
        from agents.common.provenance import collect

        document["provenance"] = collect()
        write_text(args.json, json.dumps(document, indent=2) + "\n")
    if results is not None:
        print("\n".join(summary_lines(results)))
    for claim, r in claim_results.items():
        print(f"claim {claim}: holds here? {r['verdict']['holds']} (claims/{r['files'][0]})")
    times = ", ".join(f"{k} {v:.1f} s" for k, v in elapsed.items() if k != "total")
    written = ([f"{args.out}/README.md"] if results is not None else []) \
        + ([f"{args.out}/claims/"] if claim_results else []) + ([str(args.json)] if args.json else [])
    print(f"wrote {', '.join(written)}" + (" and the figures" if plots else "")
          + f" in {elapsed['total']:.1f} s ({times})")
    return 0
