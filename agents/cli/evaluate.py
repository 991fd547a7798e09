"""``vfl evaluate``: policies x maneuvers x slots x noise levels x seeds, common random numbers.

Every policy meets the same leader trajectory, start and pixel-noise sequence.  Defaults: the
shipped learned follower, the tuned baselines (observer-tuned, fl-tuned) and the paper's
controllers at their defaults (fl-full, which needs the leader's velocity, as a reference row;
the others see only the camera), on the held-out
maneuvers (paper, weave, figure_eight, stop_and_go) at each held-out slot ((1.5, 1) the paper's,
(1, -1), (2.5, 1.5), (2, -0.5)), 5 seeds, noise-free and with 1 px of pixel noise.

Reports a ranking (mean RMS image error over all scenarios, 95 % t-interval over seeds), the
separation and bearing errors in the leader's frame, action rate and effort, RMS by slot and by
maneuver; with --n-followers 3 or 5, per-follower late peaks and the amplification per link from a
follower to its parent follower (none in a wedge, whose followers all follow the leader).

Policies: pretrained, observer-tuned, fl-tuned, observer, fl-full, fl-speed, fl-none, random,
observer-comp and fl-comp (the tuned ones told the env's nominal latency and actuator lag),
sb3:PATH (a ``vfl train`` run directory or model zip), rllib:PATH, or your own as module:factory or
path/to/file.py:factory (factory(env) returns an object with predict; docs/policies.md), each
optionally NAME=SPEC, the label in the tables, plots and JSON (and for --compare/--against).
Maneuvers: paper, straight, circle, weave, figure_eight, stop_and_go, random, or your own
``t -> (v, w)`` as module:fn or path/to/file.py:fn (optionally NAME=...).  module: and file.py:
are found from the current folder too.

A set of training runs is one policy, NAME=sb3:GLOB (e.g. ppo=sb3:runs/ppo-seed*): each match is
scored as its own member NAME/RUN, and the set is reported over training seeds with rliable (IQM and
mean with bootstrap CIs, the spread over training and evaluation seeds, the probability of
improvement over the best scripted baseline; needs the stats extra); with --out also stats.json,
marl_eval.json, performance profiles and the runs' learning curves.

Prints markdown tables; --csv, --json and --out (PNG plots) save the results.

Each policy runs as one batched rollout (every scenario x seed x noise level a row of one batch,
one predict per step); --workers spreads the policies over processes (default: every core), with
results identical to --workers 1 (which shows per-episode progress; more workers advance the bar
a policy at a time).

Examples:

    vfl evaluate --out plots                                     # the benchmark of the README
    vfl evaluate --policies mine=./my_follower.py:make observer-tuned fl-tuned --out plots
    vfl evaluate --policies mine=sb3:runs/mine observer-tuned --compare mine --seeds 3
    vfl evaluate --policies "ppo=sb3:runs/ppo-seed*" observer observer-tuned --out seeds   # 5 seeds
    vfl evaluate --policies observer --maneuvers zig=./my_maneuver.py:zigzag --slots 1.5,1 --noise 0
    vfl evaluate --n-followers 3 --policies pretrained observer-tuned --seeds 3   # a chain of 3
    vfl evaluate --sweep latency_steps=0,1,2,4 --sweep calibration_error=0,0.05,0.1 --out robustness

--sweep NAME=V1,V2,... (repeatable) runs the benchmark at each level of the env keyword NAME, one
sweep at a time (every other keyword at its default), with the same seeds, leaders and noise at
every level (common random numbers); a tuple keyword such as actuator_tau takes one number for both
channels (actuator_tau=0,0.1,0.3) or the components joined by ':' (actuator_tau=0:0,0.1:0.05).  It
prints a table per sweep (policy x level: mean RMS [95 % CI] and episodes lost of the total) and
where each policy breaks; --out gets sweep_NAME.md and sweep_NAME.png (mean RMS with CI against the
level, one line per policy, lost episodes ringed, a panel per --noise level) and breaking_points.md,
--json and --csv the records with their sweep and level (agents/benchmark/sweep.py).
"""

from __future__ import annotations

import argparse
import contextlib
import sys


def _slot(text: str) -> tuple[float, float] | str:
    if text.startswith("train:"):  # training-distribution draws, expanded (and checked) by _check
        return text
    try:
        a, b = (float(x) for x in text.strip("()").split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"a slot is X1,X2 (two numbers), got {text!r}") from exc
    return a, b


def add_parser(sub) -> None:
    from agents.benchmark.harness import (
        DEFAULT_MANEUVERS,
        DEFAULT_NOISE,
        DEFAULT_POLICIES,
        DEFAULT_SEEDS,
        DEFAULT_SLOTS,
    )
    from agents.cli.options import policy_help

    p = sub.add_parser("evaluate", help="benchmark policies on maneuvers x seeds (common random numbers)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policies", nargs="+", default=list(DEFAULT_POLICIES), metavar="SPEC",
                   help=f"{policy_help()} (default: %(default)s)")
    p.add_argument("--maneuvers", nargs="+", default=list(DEFAULT_MANEUVERS), metavar="NAME",
                   help="maneuver names, module:fn or path/to/file.py:fn (fn(t) -> (v, w)), each "
                        "optionally NAME=SPEC; train:K: the random leaders of K training-distribution draws "
                        "no training run uses (the in-distribution test) (default: %(default)s)")
    p.add_argument("--slots", nargs="+", type=_slot, default=list(DEFAULT_SLOTS), metavar="X1,X2",
                   help="desired image-plane slots, one scenario column each; train:K: the slots of K "
                        "training-distribution draws (default: the held-out slots %(default)s)")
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
    p.add_argument("--out", metavar="DIR", help="write PNG plots (error vs time, paths; first slot) here")
    p.add_argument("--readme", metavar="PATH", nargs="+",
                   help="write the ranking and pivot tables into each PATH between "
                        "<!-- begin: SECTION --> and <!-- end: SECTION -->")
    p.add_argument("--readme-section", default="evaluate", metavar="SECTION",
                   help="section name for --readme (default %(default)s)")
    p.add_argument("--compare", metavar="POLICY", default=None,
                   help="add a table of POLICY (a --policies label) against the best of --against "
                        "per scenario")
    p.add_argument("--against", nargs="+", metavar="POLICY", default=None,
                   help="baselines for --compare (labels; default: every other policy)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes to spread the policies over (default: every core this process may "
                        "use); the results do not depend on it")
    p.add_argument("--sweep", action="append", default=None, metavar="NAME=V1,V2,...",
                   help="run the benchmark at each level of the env keyword NAME (repeatable, one sweep at a "
                        "time; a tuple keyword's level: one number for both channels or the components "
                        "joined by ':'); tables, plots and JSON per sweep (see above)")
    p.add_argument("--no-progress-bar", "--no-progress", dest="no_progress_bar",
                   action="store_true", help="no progress bar")


def run(args) -> int:
    from agents.benchmark.harness import run as run_eval

    sweeps, items, groups = _check(args)
    config = {k: v for k, v in (("dt", args.dt), ("max_steps", args.max_steps), ("dropout", args.dropout))
              if v is not None}
    if sweeps is not None:
        return _run_sweeps(args, sweeps, config, items, groups)
    try:
        seeds = range(args.seed_offset, args.seed_offset + args.seeds)
        bench = run_eval(items, args.maneuvers, seeds, args.noise, slots=args.slots,
                         n_followers=args.n_followers,
                         formation=args.formation, start=args.start,
                         progress=not args.no_progress_bar, workers=args.workers, **config)
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    try:
        sys.stdout.write(bench.markdown(compare=args.compare, against=args.against))
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    extra = ""
    if len(set(groups.values())) < len(groups):  # a set of runs: the statistics over training seeds
        extra = _training_seeds(bench, items, groups, args)
    _write(bench, args, extra, items)
    return 0


def _training_seeds(bench, items, groups, args) -> str:
    """The rliable table of :mod:`agents.benchmark.stats` on stdout (and returned, for
    ``--readme``); with ``--out``, also ``stats.json``, ``marl_eval.json``, a performance profile per
    noise level and the learning curves of the runs that have a ``validation_episodes.csv``."""
    from agents.benchmark import stats
    from agents.common.paths import write_json
    from agents.policies.registry import POLICY_SPECS
    from agents.policies.runsets import run_folders
    from agents.policies.specs import parse_spec

    records = bench.records
    scripted = [parse_spec(item).name for item in items  # the references: built-in scripted baselines
                if isinstance(item, str) and parse_spec(item).spec in POLICY_SPECS
                and parse_spec(item).spec != "pretrained"]
    rows = stats.group_stats(records, groups, bench.noise_levels, candidates=scripted)
    text = stats.stats_markdown(rows)
    sys.stdout.write("\n" + text)
    if not args.out:
        return text
    from pathlib import Path

    out = Path(args.out)
    curves = stats.read_curves(run_folders(items))
    paths = [write_json(out / "stats.json", {"groups": groups, "rows": rows}),
             write_json(out / "marl_eval.json", stats.marl_eval_json(records, groups, curves))]
    for noise in bench.noise_levels:
        paths.append(stats.plot_profiles(records, groups, noise, out / f"profiles_noise{noise:g}px.png"))
    if curves:
        paths.append(stats.plot_learning_curves(curves, groups, out / "learning_curves.png"))
    for path in paths:
        print(f"wrote {path}", file=sys.stderr)
    return text


def _check(args):
    """Refuse bad flags and outputs before the (long) run: ``SystemExit`` naming the flag; returns the
    parsed ``--sweep`` levels (None without it), the policies to score with sets of runs expanded,
    and ``{label: group}`` (:mod:`agents.policies.runsets`).

    (Over ~60 lines: one check per flag, in the order of the help, all before any work; a list, not
    branching logic.)
    """
    from agents.benchmark.distribution import expand_test_maneuvers, expand_test_slots
    from agents.policies.runsets import expand_runsets
    from agents.policies.specs import check_names, parse_spec

    try:  # train:K: the in-distribution test draws (agents.benchmark.distribution.in_distribution_draws)
        args.maneuvers = expand_test_maneuvers(args.maneuvers)
        args.slots = expand_test_slots(args.slots)
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    if args.seeds < 1:
        raise SystemExit(f"vfl evaluate: --seeds must be >= 1, got {args.seeds}")
    if args.seed_offset < 0 or args.seed_offset + args.seeds > 2**63:
        raise SystemExit("vfl evaluate: --seed-offset must be an integer >= 0 with --seed-offset + --seeds "
                         f"<= 2**63 (the benchmark's tables hold seeds as 64-bit signed integers; the envs "
                         f"themselves take any seed), got --seed-offset {args.seed_offset} with --seeds "
                         f"{args.seeds}")
    if args.n_followers < 1:
        raise SystemExit(f"vfl evaluate: --n-followers must be >= 1, got {args.n_followers}")
    _check_size(args)
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"vfl evaluate: --workers must be >= 1, got {args.workers}")
    if args.n_followers == 1 and args.formation != "chain":
        raise SystemExit(f"vfl evaluate: --formation {args.formation} needs --n-followers > 1 (one follower "
                         "has no formation)")
    try:
        check_names([parse_spec(p).name for p in args.policies])
        items, groups = expand_runsets(args.policies)
        labels = list(groups)
        check_names(labels)
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: --policies: {exc}") from exc
    from agents.cli.extras import require_for_policies

    require_for_policies("evaluate", items)  # a learned follower without the train extra: one line
    if len(set(groups.values())) < len(groups) and not args.sweep:  # a sweep lists the members
        from agents.benchmark.stats import require_rliable

        try:
            require_rliable()
        except ImportError as exc:
            raise SystemExit(f"vfl evaluate: --policies: {exc}") from exc
    sweeps = None
    if args.sweep:
        from agents.benchmark.sweep import parse_sweeps

        if args.compare or args.against:
            raise SystemExit("vfl evaluate: --compare/--against do not apply with --sweep (a sweep's table "
                             "compares every policy at each level); drop them")
        try:
            sweeps = parse_sweeps(args.sweep)
        except ValueError as exc:
            raise SystemExit(f"vfl evaluate: {exc}") from exc
    for name in ([args.compare] if args.compare else []) + list(args.against or []):
        if name not in labels:
            raise SystemExit(f"vfl evaluate: --compare/--against {name!r} is not one of the --policies "
                             f"labels {labels}")
    if args.readme:  # refuse a file without the markers before the (long) run
        from pathlib import Path

        from agents.tools.readme import replace_section

        for path in args.readme:
            try:
                if not Path(path).is_file():
                    raise ValueError(f"no file {path!r} to write section {args.readme_section!r} into")
                replace_section(Path(path).read_text(), args.readme_section, "")
            except ValueError as exc:
                raise SystemExit(f"vfl evaluate: --readme: {exc}") from exc
    from agents.common.paths import check_distinct, check_output_dir, check_output_file

    try:  # a bad path would otherwise fail only at the end
        for flag, value in (("--csv", args.csv), ("--summary-csv", args.summary_csv), ("--json", args.json)):
            check_output_file(flag, value)
        if args.out:
            check_output_dir("--out", args.out)
        check_distinct({"--csv": args.csv, "--summary-csv": args.summary_csv, "--json": args.json,
                        "--out": args.out, **{f"--readme {p}": p for p in args.readme or ()}},
                       _input_files(args))
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    return sweeps, items, groups


#: floats a benchmark rollout keeps per row, follower and sample (agents.benchmark.harness._RECORD:
#: formation error 1, relative state 3, action 2, leader pose 3, follower pose 3)
_FLOATS_PER_SAMPLE = 12


def _check_size(args) -> None:
    """Refuse a run whose recorded series would pass ``VFL_EVAL_MAX_MB`` (default 4096 MiB) per policy:
    rows (seeds x maneuvers x slots x noise levels x followers) x (steps + 1) x 12 floats."""
    import math

    dt = args.dt if args.dt is not None and math.isfinite(args.dt) and args.dt > 0 else 0.05
    steps = args.max_steps if args.max_steps is not None else max(1, round(30.0 / dt))
    rows = args.seeds * len(args.maneuvers) * len(args.slots) * len(args.noise) * args.n_followers
    mib = rows * (max(steps, 0) + 1) * _FLOATS_PER_SAMPLE * 8 / 2**20
    from agents.common.limits import env_limit

    try:
        limit = env_limit("VFL_EVAL_MAX_MB", 4096)
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    if mib > limit:
        length = (f"--max-steps {args.max_steps}" if args.max_steps is not None
                  else f"30 s / dt = {steps} steps")
        raise SystemExit(f"vfl evaluate: {rows} rows (seeds x maneuvers x slots x noise levels x followers) "
                         f"x {length} would record {mib:.0f} MiB per policy; at most {limit:g} MiB (the "
                         "environment variable VFL_EVAL_MAX_MB lifts the limit): give fewer seeds or "
                         "scenarios, or shorter episodes")


def _input_files(args) -> dict[str, str]:
    """The files the run reads, which no output may name: the models (and normalisers) of ``sb3:``
    policies and the user's policy and maneuver files."""
    from pathlib import Path

    from agents.policies.specs import is_user_spec, parse_spec

    inputs: dict[str, str] = {}
    for flag, specs in (("--policies", args.policies), ("--maneuvers", args.maneuvers)):
        for text in specs:
            if not isinstance(text, str):  # a train:K leader, drawn (no file)
                continue
            with contextlib.suppress(ValueError):
                spec = parse_spec(text).spec
                if spec.startswith("sb3:") and spec[4:]:
                    path = Path(spec[4:]).expanduser()
                    folder = path if path.is_dir() else path.parent
                    for name in ("model.zip", "vecnormalize.pkl", "train_args.json"):
                        inputs[f"an input of {flag} {text} ({name})"] = str(folder / name)
                    if not path.is_dir():
                        inputs[f"the model of {flag} {text}"] = str(path)
                elif is_user_spec(spec) and spec.rpartition(":")[0].endswith(".py"):
                    inputs[f"the file of {flag} {text}"] = spec.rpartition(":")[0]
    return inputs


def _write(bench, args, extra: str = "", items=()) -> None:
    """The run's files: ``--csv``, ``--summary-csv``, ``--json`` (with the provenance of ``items``, the
    policy specs), the figures in ``--out``, the ``--readme`` sections (with ``extra``, the
    training-seed table, at their end)."""
    from agents.common.provenance import collect

    bench.provenance = collect(items)
    if args.csv:
        bench.write_csv(args.csv)
    if args.summary_csv:
        bench.write_csv(args.summary_csv, summary=True)
    if args.json:
        bench.write_json(args.json)
    if args.out:
        for path in bench.plot(args.out):
            print(f"wrote {path}", file=sys.stderr)
    if args.readme:
        from agents.tools.readme import write_section

        text = bench.markdown(full=False, compare=args.compare, against=args.against)
        if extra:
            text = text.rstrip("\n") + "\n\n" + extra
        try:
            for path in args.readme:
                write_section(path, args.readme_section, text)
        except ValueError as exc:
            raise SystemExit(f"vfl evaluate: {exc}") from exc


def _run_sweeps(args, sweeps, config: dict, items, groups: dict[str, str]) -> int:
    """``--sweep``: every level checked against the env first, then the benchmark per level (a set of
    runs as its members, one row each; ``groups``: member label -> set, for the figures' colours)."""
    from agents.benchmark.sweep import check_sweeps, run_sweeps

    group = {"n_followers": args.n_followers, "formation": args.formation} if args.n_followers > 1 else {}
    try:  # a bad level gets the env's own message before any episode
        check_sweeps(sweeps, {**config, **group}, args.slots)
        seeds = range(args.seed_offset, args.seed_offset + args.seeds)
        result = run_sweeps(items, args.maneuvers, seeds, args.noise, sweeps, slots=args.slots,
                            n_followers=args.n_followers, formation=args.formation, start=args.start,
                            progress=not args.no_progress_bar, workers=args.workers, **config)
    except ValueError as exc:
        raise SystemExit(f"vfl evaluate: {exc}") from exc
    result.groups = dict(groups)
    sys.stdout.write(result.markdown() + "\n" + result.breaking_markdown())
    from agents.common.provenance import collect

    result.provenance = collect(items)
    if args.csv:
        result.write_csv(args.csv)
    if args.summary_csv:
        result.write_csv(args.summary_csv, summary=True)
    if args.json:
        result.write_json(args.json)
    if args.out:
        for path in result.write(args.out):
            print(f"wrote {path}", file=sys.stderr)
    if args.readme:
        from agents.tools.readme import write_section

        try:
            for path in args.readme:
                write_section(path, args.readme_section, result.section(path, args.out))
        except ValueError as exc:
            raise SystemExit(f"vfl evaluate: {exc}") from exc
    return 0
