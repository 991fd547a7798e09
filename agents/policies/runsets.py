"""A set of training runs as one policy: ``NAME=sb3:GLOB`` (or ``rllib:GLOB``).

``vfl evaluate --policies ppo=sb3:runs/ppo-seed*`` scores every run the pattern matches (a ``vfl
train`` run folder or a model ``.zip``), each as its own member policy ``NAME/RUN`` (``ppo/ppo-seed0``,
...), under the same leaders, seeds and noise as every other policy; :mod:`agents.benchmark.stats`
then reports the set over training seeds x evaluation seeds x scenarios.  The pattern is a
:mod:`glob` pattern relative to the current folder (``**`` is recursive); the matches are sorted by
name.  A spec without ``*``, ``?`` or ``[`` is one run, as before.

>>> specs, groups = expand_runsets(["observer-tuned"])
>>> specs, groups
(['observer-tuned'], {'observer-tuned': 'observer-tuned'})
"""

from __future__ import annotations

import glob
from collections.abc import Sequence
from pathlib import Path

from agents.policies.specs import RESERVED_PREFIXES, parse_spec

__all__ = ["expand_runsets", "is_runset", "run_folders"]

_MAGIC = set("*?[")


def is_runset(spec: str) -> bool:
    """Whether ``spec`` (without its ``NAME=``) is ``sb3:``/``rllib:`` with a glob pattern."""
    prefix, sep, path = spec.partition(":")
    return bool(sep and prefix in RESERVED_PREFIXES and _MAGIC & set(path))


def _matches(pattern: str) -> list[str]:
    out = []
    for match in sorted(glob.glob(pattern, recursive=True)):
        p = Path(match)
        if p.is_dir() and ((p / "model.zip").is_file() or (p / "checkpoint").exists()
                           or any(p.glob("*.json"))):
            out.append(match)
        elif p.is_file() and p.suffix == ".zip":
            out.append(match)
    return out


def expand_runsets(policies: Sequence[str]) -> tuple[list[str | tuple[str, str]], dict[str, str]]:
    """``--policies`` entries -> (what to score, ``{member label: group label}``).

    A run-set entry ``NAME=sb3:GLOB`` becomes one ``("NAME/RUN", "sb3:MATCH")`` per match (``RUN``
    the match's name, ``.zip`` dropped; :func:`agents.benchmark.harness.run` takes such pairs);
    every other entry stays as it is and maps to its own label.  ``ValueError`` naming the
    spec when a pattern matches no run, or when a run-set has no ``NAME=`` (its members need a
    common label)."""
    specs: list[str | tuple[str, str]] = []
    groups: dict[str, str] = {}
    for text in policies:
        entry = parse_spec(text)
        if not is_runset(entry.spec):
            specs.append(text)
            groups[entry.name] = entry.name
            continue
        if entry.name == entry.spec:
            raise ValueError(f"policy spec {text!r}: a set of runs needs a label, e.g. ppo={entry.spec}")
        prefix, _, pattern = entry.spec.partition(":")
        matches = _matches(pattern)
        if not matches:
            raise ValueError(f"policy spec {text!r}: no run matches {pattern!r} (looked in {Path.cwd()}; a "
                             "run is a vfl train folder or a model .zip)")
        _check_same_recipe(text, matches)
        for match in matches:
            run = Path(match).name.removesuffix(".zip")
            if run in ("model", "best"):  # runs/x/model.zip, runs/x/best: the run's folder names it
                run = Path(match).parent.name if run == "model" else f"{Path(match).parent.name}-best"
            label = f"{entry.name}/{run}"
            if label in groups:
                raise ValueError(f"policy spec {text!r}: two matches are both named {run!r}; use a pattern "
                                 "that matches one file per run")
            specs.append((label, f"{prefix}:{match}"))
            groups[label] = entry.name
    return specs, groups


#: the settings every member of a set of runs must share (from each run's train_args.json): the recipe;
#: the seed, the folders, validation, checkpoints and threads may differ
SHARED = ("algo", "env", "sensing", "leader_velocity", "n_followers", "formation", "total_timesteps",
          "hyperparams", "n_envs", "history", "maneuvers", "maneuver_weights", "gap", "overrides")


def _stored(match: str) -> dict | None:
    """A match's ``train_args.json`` (a run folder, its ``best/`` or its model file), or None."""
    import json

    folder = Path(match)
    if not folder.is_dir():
        folder = folder.parent
    if folder.name == "best":
        folder = folder.parent
    path = folder / "train_args.json"
    if not path.is_file():
        return None
    try:
        stored = json.loads(path.read_text())
        return stored if isinstance(stored.get("args"), dict) else None
    except (ValueError, AttributeError):
        return None


def _budget(stored: dict) -> int | None:
    """The env steps a finished run trained (its summary's ``total_timesteps``: the flag's or the
    hyperparameter file's budget, rounded up to whole rollouts), else ``total_timesteps`` as given."""
    summary = stored.get("summary") if isinstance(stored.get("summary"), dict) else {}
    return summary.get("total_timesteps") or stored["args"].get("total_timesteps")


def _check_same_recipe(text: str, matches: list[str]) -> None:
    """``ValueError`` naming the first member of a set whose stored recipe (:data:`SHARED`, the settings
    of its ``train_args.json`` as given: algorithm, env kind, observation, budget, hyperparameter file,
    envs, history, leaders, gap, ``--set`` overrides) differs from the first member's: a foreign run in
    the set.  The settings are compared as given, so one recipe given in two forms (a file against the
    same values as ``--set``) counts as two; only the budget is compared as trained (the env steps of a
    finished run, so ``--total-timesteps N`` and a file's N are one budget).  Members without
    ``train_args.json`` are not compared."""
    first = None
    for match in matches:
        stored = _stored(match)
        if stored is None:
            continue
        key = {k: stored["args"].get(k) for k in SHARED}
        key["total_timesteps"] = _budget(stored)
        if first is None:
            first = (match, key)
            continue
        differ = {k: (first[1][k], key[k]) for k in SHARED if key[k] != first[1][k]}
        if differ:
            raise ValueError(f"policy spec {text!r}: run {match!r} does not belong with {first[0]!r}: "
                             + ", ".join(f"{k} {b!r} (not {a!r})" for k, (a, b) in differ.items())
                             + "; a set of runs is one recipe over training seeds, given by the same flags")


def run_folders(policies: Sequence[str | tuple[str, str]]) -> dict[str, str]:
    """``{label: run folder}`` of :func:`expand_runsets`'s entries that are ``vfl train`` folders
    with a ``validation.csv`` (the learning curves)."""
    out = {}
    for item in policies:
        entry = parse_spec(item) if isinstance(item, str) else item
        prefix, sep, path = entry[1].partition(":")
        if sep and prefix in RESERVED_PREFIXES:
            folder = Path(path)
            if folder.is_file():
                folder = folder.parent
            if (folder / "validation.csv").is_file():
                out[entry[0]] = str(folder)
    return out
