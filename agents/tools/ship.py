"""Choose and copy the shipped learned followers, by a rule fixed before any held-out evaluation.

The rule reads only each run's **training-side validation score** (the last row of its
``validation.csv``: :mod:`agents.training.validation`, 16 training-distribution scenarios, each
noise-free and at 1 px; the score of the last model, the one ``model.zip`` holds), never a held-out
maneuver or slot:

- ``pretrained-ALGO`` (``agents/pretrained/ALGO/``) is the **median** training seed of that algorithm's
  recipe: the runs sorted by validation score, the one in the middle (for an even count the worse of
  the two middle ones: no favourable draw);
- ``pretrained`` (``agents/pretrained/``) is the ``pretrained-ALGO`` with the **lowest** validation score;
- ``pretrained-formation`` (``agents/pretrained/formation/``) is the median training seed of the PPO
  runs trained with ``--env formation`` (their follower scored alone on the same validation set, by
  ``python -m agents.training.validation RUN``); it is not a candidate of ``pretrained``.

::

    python -m agents.tools.ship ppo "docs/learning/runs/seeds/ppo-lin2m-seed*" --overwrite
    python -m agents.tools.ship --pretrained --overwrite
    python -m agents.tools.ship formation "docs/learning/runs/seeds/ppo-form-seed*" --overwrite

Each copy writes ``SHIPPED.json`` beside the model (the rule, every candidate's score, the choice, the
sha256 of the files copied, the command); files are copied atomically, and a folder that holds a model
is replaced only with ``--overwrite``.
"""

from __future__ import annotations

import argparse
import csv
import glob
import hashlib
import io
import json
import os
import shlex
import shutil
import sys
from pathlib import Path
from typing import Any

from agents.common.paths import write_json
from agents.policies.shipped import PRETRAINED_DIR, SHIPPED_ALGOS, SHIPPED_NAMES, SHIPPED_RECIPES

__all__ = ["validation_score", "median_run", "ship_algo", "ship_pretrained", "card", "validation_table",
           "FILES", "main"]

#: the files of a run that a shipped follower holds
FILES = ("model.zip", "vecnormalize.pkl", "train_args.json", "validation.csv")

RULE_ALGO = ("the median training seed by training-side validation score (last row of validation.csv; for "
             "an even count the worse of the two middle ones)")
RULE_PRETRAINED = "the pretrained-ALGO follower with the lowest training-side validation score"


def validation_score(run: str | Path) -> dict[str, Any]:
    """``{"run", "env_steps", "score", "lost"}`` of a run's last validation row (its last model)."""
    path = Path(run) / "validation.csv"
    if not path.is_file():
        raise ValueError(f"run {str(run)!r} has no validation.csv (train it with --val-freq)")
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    if not rows:
        raise ValueError(f"{path} has no validation row")
    last = rows[-1]
    return {"run": str(run), "env_steps": int(last["env_steps"]), "score": float(last["score"]),
            "lost": int(float(last["lost"]))}


def median_run(runs: list[str | Path]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The median run by validation score and every candidate, best first."""
    if not runs:
        raise ValueError("runs must name at least one run folder")
    scored = sorted((validation_score(r) for r in runs), key=lambda c: (c["score"], c["run"]))
    return scored[len(scored) // 2], scored


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _copy(source: Path, dest: Path, overwrite: bool, record: dict[str, Any]) -> dict[str, Any]:
    """Copy the run's :data:`FILES` into ``dest``: every file is copied to a temporary name beside its
    target first, and only when all are copied are they renamed into place, one after the other (a
    failure while copying leaves the shipped set as it was)."""
    held = [f for f in (*FILES, "SHIPPED.json") if (dest / f).is_file()]
    if held and not overwrite:
        raise ValueError(f"{dest} already holds {held}; pass --overwrite to replace them")
    missing = [f for f in FILES[:2] if not (source / f).is_file()]
    if missing:
        raise ValueError(f"run {str(source)!r} lacks {missing}")
    dest.mkdir(parents=True, exist_ok=True)
    staged = {}
    try:
        for name in FILES:
            if (source / name).is_file():
                tmp = dest / f".{name}.shipping"
                shutil.copyfile(source / name, tmp)
                staged[name] = tmp
        files = {name: _sha256(tmp) for name, tmp in staged.items()}
        for name, tmp in staged.items():
            os.replace(tmp, dest / name)
    finally:
        for tmp in staged.values():
            tmp.unlink(missing_ok=True)
    for name in FILES:  # a file of an earlier shipped run that this run does not have
        if name not in staged and (dest / name).is_file():
            (dest / name).unlink()
    record = {**record, "files": files}
    write_json(dest / "SHIPPED.json", record)
    return record


def ship_algo(algo: str, runs: list[str | Path], dest: Path | None = None, overwrite: bool = False,
              command: str = "") -> dict[str, Any]:
    """Copy the median run of ``runs`` to ``agents/pretrained/ALGO`` (or ``dest``); ``algo`` is one of
    :data:`SHIPPED_NAMES` (a recipe of :data:`SHIPPED_RECIPES` names its algorithm and env kind)."""
    if algo not in SHIPPED_NAMES:
        raise ValueError(f"algo must be one of {SHIPPED_NAMES}, got {algo!r}")
    want_algo, want_env = SHIPPED_RECIPES.get(algo, (algo, "single"))
    chosen, candidates = median_run(runs)
    for c in candidates:
        try:
            args = json.loads((Path(c["run"]) / "train_args.json").read_text())["args"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"run {c['run']!r} has no readable train_args.json ({exc}); ship runs of "
                             "vfl train") from None
        if args.get("algo") != want_algo:
            raise ValueError(f"run {c['run']!r} was trained with --algo {args.get('algo')}, not {want_algo}")
        if args.get("env", "single") != want_env:
            raise ValueError(f"run {c['run']!r} was trained with --env {args.get('env', 'single')}, not "
                             f"{want_env} (pretrained-{algo})")
    from agents.policies.runsets import _check_same_recipe

    _check_same_recipe(f"ship {algo}", [c["run"] for c in candidates])  # one recipe over training seeds
    record = {"spec": f"pretrained-{algo}", "rule": RULE_ALGO, "chosen": chosen, "candidates": candidates,
              "command": command}
    return _copy(Path(chosen["run"]), dest or PRETRAINED_DIR / algo, overwrite, record)


def ship_pretrained(root: Path = PRETRAINED_DIR, overwrite: bool = False,
                    command: str = "") -> dict[str, Any]:
    """Copy the best ``pretrained-ALGO`` (lowest validation score) to ``root`` itself."""
    candidates = [{**validation_score(root / a), "run": a, "spec": f"pretrained-{a}"}
                  for a in SHIPPED_ALGOS if (root / a / "validation.csv").is_file()]
    if not candidates:
        raise ValueError(f"no pretrained-ALGO follower in {root} (ship one first)")
    candidates.sort(key=lambda c: (c["score"], c["spec"]))
    record = {"spec": "pretrained", "rule": RULE_PRETRAINED, "chosen": candidates[0],
              "candidates": candidates, "command": command}
    return _copy(root / candidates[0]["spec"][len("pretrained-"):], root, overwrite, record)


def _retrain(args: dict[str, Any]) -> str:
    flags = [f"--algo {args['algo']}", f"--seed {args['seed']}"]
    if args.get("env", "single") != "single":
        flags.append(f"--env {args['env']}")
    if args.get("total_timesteps"):
        flags.append(f"--total-timesteps {args['total_timesteps']}")
    flags += [f"--set {k}={v}" for k, v in sorted((args.get("overrides") or {}).items())]
    if args.get("val_freq"):
        flags.append(f"--val-freq {args['val_freq']}")
    return "vfl train " + " ".join(flags) + " --save-dir runs/NAME"


def card(root: Path = PRETRAINED_DIR) -> str:
    """The model card's table of the shipped followers, from their ``SHIPPED.json`` and ``train_args.json``
    (``python -m agents.tools.ship --card``)."""
    lines = ["| spec | algorithm | the run shipped | env steps | validation score | lost | candidates | "
             "re-train (one command) | its wall time here (s) |",
             "|---|---|---|---:|---:|---:|---:|---|---:|"]
    for spec, folder in [("pretrained", root)] + [(f"pretrained-{a}", root / a) for a in SHIPPED_NAMES]:
        if not (folder / "SHIPPED.json").is_file():
            continue
        rec = json.loads((folder / "SHIPPED.json").read_text())
        stored = json.loads((folder / "train_args.json").read_text())
        args, summary = stored["args"], stored.get("summary") or {}
        c = rec["chosen"]
        run = c.get("spec") or Path(c["run"]).name
        if "spec" in c:  # pretrained: the run behind the chosen pretrained-ALGO
            inner = json.loads((root / c["spec"][len("pretrained-"):] / "SHIPPED.json").read_text())
            run = f"{c['spec']} ({Path(inner['chosen']['run']).name})"
        algo = {"ppo_lstm": "RecurrentPPO"}.get(args["algo"], args["algo"].upper())
        if args.get("env", "single") != "single":
            algo += f" ({args['env']}, {args.get('n_followers', 3)} followers)"
        lines.append(f"| `{spec}` | {algo} | {run} | {c['env_steps']:,} | {c['score']:.4f} "
                     f"| {c['lost']} | {len(rec['candidates'])} | `{_retrain(args)}` "
                     f"| {summary.get('wall_time_s', '—')} |")
    return "\n".join(lines) + "\n"


def validation_table(sets: list[str]) -> str:
    """A markdown table of the training-side validation score of sets of runs (``NAME=GLOB`` each): per
    set the runs, the median run's score (the shipping rule's median), the best and the worst, and the
    lost episodes of each run (``python -m agents.tools.ship --validation NAME=GLOB ...``)."""
    lines = ["| set | runs | median run | its score | best | worst | lost per run |",
             "|---|---:|---|---:|---:|---:|---|"]
    for item in sets:
        name, sep, pattern = item.partition("=")
        if not sep or not name or not pattern:
            raise ValueError(f"--validation takes NAME=GLOB, got {item!r}")
        runs = sorted(glob.glob(pattern))
        if not runs:
            raise ValueError(f"--validation {item!r}: no run matches {pattern!r}")
        chosen, scored = median_run(runs)
        lines.append(f"| {name} | {len(scored)} | {Path(chosen['run']).name} | {chosen['score']:.4f} "
                     f"| {scored[0]['score']:.4f} | {scored[-1]['score']:.4f} "
                     f"| {', '.join(str(c['lost']) for c in scored)} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.tools.ship", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("algo", nargs="?", choices=SHIPPED_NAMES,
                        help="the algorithm of the runs (formation: PPO runs of --env formation)")
    parser.add_argument("runs", nargs="*", help="run folders or glob patterns (quoted)")
    parser.add_argument("--pretrained", action="store_true",
                        help="choose pretrained among the shipped pretrained-ALGO followers")
    parser.add_argument("--overwrite", action="store_true", help="replace a shipped model")
    parser.add_argument("--card", action="store_true", help="print the model card's table of the shipped "
                        "followers and stop")
    parser.add_argument("--validation", nargs="+", metavar="NAME=GLOB",
                        help="print the validation scores of sets of runs as a table and stop")
    ns = parser.parse_args(argv)
    command = shlex.join(["python", "-m", "agents.tools.ship", *(sys.argv[1:] if argv is None else argv)])
    if ns.card:
        sys.stdout.write(card())
        return 0
    if ns.validation:
        try:
            sys.stdout.write(validation_table(ns.validation))
        except ValueError as exc:
            raise SystemExit(f"ship: {exc}") from exc
        return 0
    try:
        if ns.pretrained:
            if ns.algo or ns.runs:
                raise ValueError("--pretrained takes no algo or runs")
            record = ship_pretrained(overwrite=ns.overwrite, command=command)
        else:
            if not ns.algo:
                raise ValueError("give an algo and its runs, or --pretrained")
            runs = sorted({m for pattern in ns.runs for m in (glob.glob(pattern) or [pattern])})
            record = ship_algo(ns.algo, runs, overwrite=ns.overwrite, command=command)
    except ValueError as exc:
        raise SystemExit(f"ship: {exc}") from exc
    c = record["chosen"]
    print(f"{record['spec']}: {c['run']} (validation score {c['score']:.4f}, lost {c['lost']}) of "
          f"{len(record['candidates'])} candidates")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
