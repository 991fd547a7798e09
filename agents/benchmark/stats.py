"""Statistics over training seeds, the way the RL field reports them (rliable, Agarwal et al. 2021).

A policy here is a *group*: one scripted controller (one "run") or a set of training runs
(:mod:`agents.policies.runsets`, ``ppo=sb3:runs/ppo-seed*``).  For each group and noise level the
scores form a ``(runs, tasks)`` matrix: a task is a scenario (maneuver x slot), a run's score on it
the mean RMS image error over the evaluation seeds.  rliable wants higher = better, so it is given
``-RMS`` and the results are turned back into RMS (lower = better) here.

- **IQM and mean** with stratified bootstrap 95 % CIs over runs (``rly.get_interval_estimates``);
  a group of one run has no training-seed interval (its CI then only says so: lo = hi).
- **The two variabilities apart**: ``sd_train`` is the standard deviation over runs of a run's mean
  (training seeds), ``sd_eval`` the mean over runs and tasks of the standard deviation over
  evaluation seeds.
- **Probability of improvement** over the best scripted baseline of the noise level (of the
  ``candidates``, the one with the lowest mean; ``vfl evaluate`` passes the built-in scripted
  policies of its ``--policies``, never ``pretrained``): P(a run of the group has a lower RMS on a
  task than a run of the baseline), averaged over tasks, with its bootstrap CI (rliable's bootstrap of
  :func:`probability_of_improvement`, a vectorised form of ``metrics.probability_of_improvement``).
- **Performance profiles**: the fraction of (run, task) scores at or below each RMS threshold
  (``rly.create_performance_profile``), with bootstrap bands; :func:`plot_profiles`.
- **marl-eval JSON** (:func:`marl_eval_json`): the raw-data form BenchMARL and marl-eval read.

rliable comes with the ``stats`` extra (``pip install 'vfl-env[stats]'``; it needs ``pandas<3``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["score_matrices", "group_stats", "probability_of_improvement", "stats_markdown", "marl_eval_json",
           "plot_profiles",
           "read_curves", "plot_learning_curves", "require_rliable", "group_colors"]

#: bootstrap replications (rliable's default is 50,000; 2,000 keeps a CLI run in seconds)
REPS = 2000


def require_rliable():
    """rliable's ``library`` and ``metrics`` modules, or ``ImportError`` naming the extra."""
    try:
        from rliable import library, metrics
    except ImportError as exc:  # rliable missing, or arch broken by pandas 3 (PITFALLS)
        raise ImportError("training-seed statistics need rliable: pip install 'vfl-env[stats]' (rliable with "
                          f"pandas<3); importing it failed: {exc}") from exc
    return library, metrics


def score_matrices(records: list[dict[str, Any]], groups: Mapping[str, str], noise: float,
                   metric: str = "rms") -> tuple[dict[str, np.ndarray], list[tuple[str, str]],
                                                  dict[str, list[str]]]:
    """``({group: (runs, tasks, eval seeds) array}, tasks, {group: member labels})`` at ``noise``
    (the ``metric`` of follower 0's episodes).

    Every member and the whole grid must be present (``ValueError`` otherwise): the matrices of a
    group are only comparable over identical scenarios and seeds."""
    recs = [r for r in records if r["noise_std"] == noise and r.get("follower", 0) == 0]
    tasks = sorted({(r["maneuver"], r["slot"]) for r in recs})
    seeds = sorted({r["seed"] for r in recs})
    members: dict[str, list[str]] = {}
    for label, group in groups.items():
        members.setdefault(group, []).append(label)
    index = {(r["policy"], r["maneuver"], r["slot"], r["seed"]): r for r in recs}
    out = {}
    for group, labels in members.items():
        a = np.full((len(labels), len(tasks), len(seeds)), np.nan)
        for i, label in enumerate(labels):
            for j, (man, slot) in enumerate(tasks):
                for k, seed in enumerate(seeds):
                    rec = index.get((label, man, slot, seed))
                    if rec is None:
                        raise ValueError(f"no record of {label!r} on {man} at {slot}, seed {seed}, "
                                         f"{noise} px")
                    a[i, j, k] = rec[metric]
        out[group] = a
    return out, tasks, members


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's ``metrics.probability_of_improvement`` (the Mann-Whitney U statistic over ``m x n``
    per task, ties counting 1/2, averaged over tasks) for ``(m, tasks)`` and ``(n, tasks)`` scores,
    vectorised: rliable's calls scipy once per task, which is most of a bootstrap's time (a test
    checks the two agree)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    greater = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + 0.5 * ties))


def _interval(library, scores: dict[str, np.ndarray], func, seed: int) -> tuple[dict, dict]:
    """rliable's ``get_interval_estimates``, reproducible: its bootstraps draw their indices from
    numpy's global RNG (``np.random.choice`` in ``StratifiedBootstrap.update_indices``), not from the
    ``random_state`` they are given, so that RNG is seeded here for the call and restored after
    (without it every run gave other CIs)."""
    import warnings

    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():  # arch 7 deprecates the random_state rliable passes it
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            return library.get_interval_estimates(scores, func, reps=REPS,
                                                  random_state=np.random.RandomState(seed))
    finally:
        np.random.set_state(saved)


def group_stats(records: list[dict[str, Any]], groups: Mapping[str, str], noise_levels, *,
                reference: str | None = None, candidates=None, seed: int = 0) -> list[dict[str, Any]]:
    """One row per group and noise level (see the module docstring); ``reference``: the group that
    probabilities of improvement are against (default: per level, the one with the lowest mean of
    ``candidates``, the scripted baselines; None: every group of one run)."""
    library, metrics = require_rliable()
    rows = []
    for noise in noise_levels:
        per_seed, tasks, members = score_matrices(records, groups, noise)
        lost = {g: sum(1 for r in records if r["noise_std"] == noise and r.get("follower", 0) == 0
                       and r["policy"] in members[g] and not r["success"]) for g in per_seed}
        runs = {g: a.mean(axis=2) for g, a in per_seed.items()}
        scores = {g: -r for g, r in runs.items()}

        def aggregates(x):
            return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

        point, ci = _interval(library, scores, aggregates, seed)
        scripted = [g for g, a in runs.items()
                    if (a.shape[0] == 1 if candidates is None else g in set(candidates))]
        ref = reference if reference is not None else (
            min(scripted, key=lambda g: runs[g].mean()) if scripted else None)
        for g, r in runs.items():
            row = {"policy": g, "noise_std": noise, "runs": r.shape[0], "tasks": len(tasks),
                   "eval_seeds": per_seed[g].shape[2], "iqm": -point[g][0], "iqm_lo": -ci[g][1][0],
                   "iqm_hi": -ci[g][0][0], "mean": -point[g][1], "mean_lo": -ci[g][1][1],
                   "mean_hi": -ci[g][0][1],
                   "sd_train": float(np.std(r.mean(axis=1), ddof=1)) if r.shape[0] > 1 else None,
                   "sd_eval": (float(np.mean(np.std(per_seed[g], axis=2, ddof=1)))
                               if per_seed[g].shape[2] > 1 else None),
                   "best_run": float(r.mean(axis=1).min()), "worst_run": float(r.mean(axis=1).max()),
                   "lost": lost[g], "reference": ref, "p_better": None, "p_lo": None, "p_hi": None}
            if ref is not None and g != ref:
                p, pci = _interval(library, {"p": [scores[g], scores[ref]]},
                                   lambda x, y: np.array([probability_of_improvement(x, y)]), seed)
                row.update(p_better=float(p["p"][0]), p_lo=float(pci["p"][0][0]), p_hi=float(pci["p"][1][0]))
            rows.append(row)
    return rows


def _f(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return f"{value:.{digits}f}"


def stats_markdown(rows: list[dict[str, Any]]) -> str:
    """The table of :func:`group_stats`, one block per noise level, best IQM first."""
    if not rows:
        return ""
    first = rows[0]
    head = (f"Over training seeds (rliable): a run's score on a task (one of {first['tasks']} scenarios) is "
            f"its mean RMS over {first['eval_seeds']} evaluation seeds; IQM and mean over runs x tasks with "
            f"stratified bootstrap 95 % CIs ({REPS} replications); sd train: over the runs' means (training "
            "seeds), sd eval: over evaluation seeds (mean over runs and tasks); P(better): probability that "
            "a "
            "run has the lower RMS on a task than the reference, with its 95 % CI; lost: episodes that ended "
            "early.\n")
    lines = [head, "| policy | noise (px) | runs | IQM RMS | 95 % CI | mean RMS | 95 % CI | sd train "
             "| sd eval | best run | worst run | reference | P(better) | 95 % CI | lost |",
             "|---|---:|---:|---:|---|---:|---|---:|---:|---:|---:|---|---:|---|---:|"]
    for noise in sorted({r["noise_std"] for r in rows}):
        for r in sorted((r for r in rows if r["noise_std"] == noise), key=lambda r: r["iqm"]):
            p_ci = "—" if r["p_better"] is None else f"{_f(r['p_lo'], 2)} - {_f(r['p_hi'], 2)}"
            lines.append(
                f"| {r['policy']} | {noise:g} | {r['runs']} | {_f(r['iqm'])} "
                f"| {_f(r['iqm_lo'])} - {_f(r['iqm_hi'])} "
                f"| {_f(r['mean'])} | {_f(r['mean_lo'])} - {_f(r['mean_hi'])} | {_f(r['sd_train'])} "
                f"| {_f(r['sd_eval'])} | {_f(r['best_run'])} | {_f(r['worst_run'])} "
                f"| {r['reference'] or '—'} "
                f"| {_f(r['p_better'], 2)} | {p_ci} | {r['lost']} |")
    return "\n".join(lines) + "\n"


def marl_eval_json(records: list[dict[str, Any]], groups: Mapping[str, str],
                   curves: Mapping[str, list[dict[str, Any]]] | None = None,
                   env_name: str = "vfl_env") -> dict[str, Any]:
    """marl-eval's raw-data form: ``{env: {task: {algorithm: {run_k: {"absolute_metrics": ...}}}}}``.

    A task is ``MANEUVER@SLOT@NOISEpx``; ``run_k`` the k-th member of the group (k from 0, in
    label order); ``absolute_metrics`` lists one value per evaluation seed: ``rms`` (lower is
    better) and ``neg_rms`` (its negative, for tools that want higher = better).  ``curves``
    (``{member: validation rows}``) adds ``step_k`` entries on the task ``validation@NOISEpx``."""
    members: dict[str, list[str]] = {}
    for label, group in groups.items():
        members.setdefault(group, []).append(label)
    out: dict[str, Any] = {}
    for r in records:
        if r.get("follower", 0) != 0 or r["policy"] not in groups:
            continue
        group = groups[r["policy"]]
        task = f"{r['maneuver']}@{r['slot']}@{r['noise_std']:g}px"
        run = f"run_{members[group].index(r['policy'])}"
        metrics = out.setdefault(task, {}).setdefault(group, {}).setdefault(run, {}).setdefault(
            "absolute_metrics", {"rms": [], "neg_rms": []})
        rms = r["rms"]
        metrics["rms"].append(rms)
        metrics["neg_rms"].append(None if rms is None else -rms)
    for label, rows in (curves or {}).items():
        if label not in groups:
            continue
        group = groups[label]
        run = f"run_{members[group].index(label)}"
        for noise in sorted({row["noise_std"] for row in rows}):
            steps = sorted({row["env_steps"] for row in rows})
            entry = out.setdefault(f"validation@{noise:g}px", {}).setdefault(group, {}).setdefault(run, {})
            for k, step in enumerate(steps):
                values = [row["rms"] for row in rows
                          if row["env_steps"] == step and row["noise_std"] == noise]
                entry[f"step_{k}"] = {"step_count": int(step), "rms": values, "neg_rms": [-v for v in values]}
    return {env_name: out}


def group_colors(names: list[str]) -> dict[str, Any]:
    """One colour per name, none repeated: matplotlib's ``tab10`` up to 10 names, ``tab20`` up to 20
    (beyond, the cycle repeats)."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if len(names) <= 10 else "tab20"]
    return {name: cmap(i % cmap.N) for i, name in enumerate(names)}


def plot_profiles(records: list[dict[str, Any]], groups: Mapping[str, str], noise: float,
                  path: str | Path, seed: int = 0) -> Path:
    """Performance profiles at ``noise``: the fraction of (run, task) scores with RMS <= tau, with
    95 % bootstrap bands; one line per group."""
    import matplotlib.pyplot as plt

    from agents.common.paths import save_figure

    library, _ = require_rliable()
    per_seed, _, _ = score_matrices(records, groups, noise)
    scores = {g: -a.mean(axis=2) for g, a in per_seed.items()}
    values = np.concatenate([-s.ravel() for s in scores.values()])
    taus = np.geomspace(max(values.min(), 1e-6) * 0.8, values.max() * 1.05, 121)
    profiles, bands = library.create_performance_profile(scores, -taus[::-1], reps=REPS)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    colors = group_colors(list(scores))
    for g in scores:
        curve = profiles[g][::-1]  # fraction with -rms > -tau == rms < tau
        runs = scores[g].shape[0]  # one run: a scripted baseline or a single model, dashed
        ax.plot(taus, curve, color=colors[g], ls="-" if runs > 1 else "--",
                label=f"{g} ({runs} run{'s' if runs > 1 else ''})")
        lo, hi = bands[g][0][::-1], bands[g][1][::-1]
        ax.fill_between(taus, lo, hi, color=colors[g], alpha=0.2)
    ax.set_xscale("log")
    ax.set_xlabel("RMS image error threshold tau")
    ax.set_ylabel("fraction of runs x scenarios with RMS < tau")
    ax.set_title(f"performance profiles, {noise:g} px noise")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return out


def read_curves(folders: Mapping[str, str]) -> dict[str, list[dict[str, Any]]]:
    """``{label: rows of FOLDER/validation_episodes.csv}`` (env_steps, noise_std, episode, rms, lost)."""
    import csv

    out = {}
    for label, folder in folders.items():
        path = Path(folder) / "validation_episodes.csv"
        if path.is_file():
            with path.open(newline="") as f:
                out[label] = [{"env_steps": int(r["env_steps"]), "noise_std": float(r["noise_std"]),
                               "episode": int(r["episode"]), "rms": float(r["rms"]), "lost": int(r["lost"])}
                              for r in csv.DictReader(f)]
    return out


def plot_learning_curves(curves: Mapping[str, list[dict[str, Any]]], groups: Mapping[str, str],
                         path: str | Path) -> Path:
    """Training-side validation score (mean RMS over the validation episodes, noise-free) against
    env steps: each run thin, the group's median bold with its min-max band (``curves``: from
    :func:`read_curves`)."""
    import matplotlib.pyplot as plt

    from agents.common.paths import save_figure

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    by_group: dict[str, list[str]] = {}
    for label in curves:
        by_group.setdefault(groups.get(label, label), []).append(label)
    colors = group_colors(list(by_group))
    for group, labels in by_group.items():
        color = colors[group]
        steps = sorted({row["env_steps"] for label in labels for row in curves[label]})
        table = np.full((len(labels), len(steps)), np.nan)
        for i, label in enumerate(labels):
            for j, step in enumerate(steps):
                values = [row["rms"] for row in curves[label]
                          if row["env_steps"] == step and row["noise_std"] == 0]
                if values:
                    table[i, j] = float(np.mean(values))
            ax.plot(steps, table[i], color=color, alpha=0.35, lw=0.8)
        ax.plot(steps, np.nanmedian(table, axis=0), color=color, lw=2,
                label=f"{group} (median of {len(labels)})")
        ax.fill_between(steps, np.nanmin(table, axis=0), np.nanmax(table, axis=0), color=color, alpha=0.15)
    ax.set_xlabel("env steps")
    ax.set_ylabel("validation mean RMS (noise-free)")
    ax.set_yscale("log")
    ax.set_title("learning curves on the training-side validation set")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return out
