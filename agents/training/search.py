"""``vfl search``: a hyperparameter search for the learned followers with Optuna, as RL Zoo does it.

Each trial is one ``vfl train`` run (:func:`agents.training.train.main`) of ``steps`` env steps on the
training distribution with the settings a sampler of :data:`SPACES` draws (Optuna's TPE sampler, seeded;
the first ``startup`` trials are random), its other settings those of the algorithm's hyperparameter
file.  A trial's **objective** is its training-side validation score at the end of the run
(:mod:`agents.training.validation`: 16 training-distribution scenarios, each noise-free and at 1 px,
the mean of the per-noise mean RMS image error ``|p - p*|``, an episode that ended early scored over the
steps it lasted; the lost episodes are reported beside it), the rule :mod:`agents.tools.ship` ships by:
the last model is scored, as ``vfl train`` ships the last model.  The held-out maneuvers and slots are never
built (every training and validation config passes
:func:`agents.benchmark.distribution.check_training`).  No pruning: every trial runs its whole budget,
so the **budget** is ``trials x steps x seeds_per_trial`` env steps, stated in ``search.json``.  With
``seeds_per_trial`` K > 1 each trial trains K runs (training seeds ``seed`` .. ``seed + K - 1``, in
``OUT/trials/NNN/seed-S``) and its objective is the mean of their scores.

The study lives in ``OUT/study.db`` (SQLite): running the same command again resumes it (the finished
trials are kept, an interrupted one is run again with its settings, the sampler is seeded past the draws
it made) and refuses other settings or another algorithm's study.  A second search on one folder while
the first runs is refused, naming the first one's PID (``OUT/.vfl.lock``, :mod:`agents.common.lock`).
Each trial's run is in ``OUT/trials/NNN`` (loadable as ``sb3:OUT/trials/NNN``; with several seeds per trial
``OUT/trials/NNN/seed-S``, ``search.json``'s ``best.runs``).  After every trial, atomically:
``OUT/trials.csv`` (one row per trial: number, state, objective, score, lost, wall time, settings),
``OUT/best.yml`` (the algorithm's hyperparameter file with the best trial's settings in its
single-follower entry: ``vfl train --hyperparams OUT/best.yml``, or ``rl_zoo3.train --conf-file``) and
``OUT/search.json`` (the settings, the budget, the best trial, provenance).

>>> sorted(SPACES)
['ppo', 'ppo_lstm', 'sac', 'td3']
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from agents.common.lock import LOCK_NAME, folder_lock
from agents.common.paths import write_json, write_text
from agents.common.text import plural

__all__ = ["SearchArgs", "SPACES", "main", "check_search_args", "objective_of", "best_file_text", "report"]


def _ppo(trial) -> dict[str, Any]:
    lr = trial.suggest_float("learning_rate", 1e-4, 1e-3, log=True)
    schedule = trial.suggest_categorical("lr_schedule", ["constant", "linear"])
    return {
        "learning_rate": f"lin_{lr:.3g}" if schedule == "linear" else float(f"{lr:.3g}"),
        "n_steps": trial.suggest_categorical("n_steps", [64, 128, 256]),
        "batch_size": trial.suggest_categorical("batch_size", [512, 1024, 2048]),
        "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": trial.suggest_categorical("ent_coef", [0.0, 1e-4, 1e-3]),
        "precision_weight": trial.suggest_categorical("precision_weight", [0.0, 1.0]),
    }


def _off_policy(trial, algo: str) -> dict[str, Any]:
    out = {
        "learning_rate": float(f"{trial.suggest_float('learning_rate', 1e-4, 2e-3, log=True):.3g}"),
        "batch_size": trial.suggest_categorical("batch_size", [256, 512, 1024]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "precision_weight": trial.suggest_categorical("precision_weight", [0.0, 1.0]),
    }
    if algo == "td3":
        out["action_noise_std"] = trial.suggest_categorical("action_noise_std", [0.05, 0.1, 0.2])
    return out


#: algorithm -> sampler of a trial's settings (``vfl train --set`` keys; "lin_x": linear decay from x)
SPACES: dict[str, Callable[[Any], dict[str, Any]]] = {
    "ppo": _ppo,
    "ppo_lstm": _ppo,  # RecurrentPPO: PPO's settings (its LSTM's size stays the file's)
    "sac": lambda trial: _off_policy(trial, "sac"),
    "td3": lambda trial: _off_policy(trial, "td3"),
}

#: the settings a resumed study must share with the one stored
_STUDY_KEYS = ("algo", "steps", "seed", "startup", "n_envs", "val_episodes", "seeds_per_trial")
#: what a study stored before a key existed
_STUDY_DEFAULTS = {"seeds_per_trial": 1}


@dataclass
class SearchArgs:
    """Settings of one search (``vfl search --help`` lists the same, as flags)."""

    algo: str = "ppo"
    """``ppo``, ``sac`` or ``td3`` (a sampler of :data:`SPACES`)."""
    trials: int = 12
    """Trials in the study (a resumed study runs the missing ones)."""
    steps: int = 200_000
    """Env steps per trial (rounded up to whole rollouts by the algorithm)."""
    seed: int = 0
    """The sampler's seed and every trial's (first) training seed."""
    seeds_per_trial: int = 1
    """Training seeds per trial (``seed`` .. ``seed + seeds_per_trial - 1``); the objective is the mean of
    their validation scores (one seed picks lucky draws as much as good settings)."""
    startup: int = 4
    """Random trials before TPE models the results."""
    out: str = "runs/search"
    """The study folder."""
    n_envs: int | None = None
    """Parallel envs of every trial (None: the hyperparameter file's)."""
    val_episodes: int = 16
    """Validation scenarios of the objective (each noise-free and at 1 px)."""
    threads: int = 1
    """torch CPU threads."""
    progress: bool = False
    """One line per finished trial on stderr."""


def _count(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


def check_search_args(args: SearchArgs) -> Path:
    """``ValueError`` naming the first bad setting (before any work); the study folder as a Path."""
    from agents.common.paths import check_output_dir

    if args.algo not in SPACES:
        raise ValueError(f"algo must be one of {sorted(SPACES)}, got {args.algo!r}")
    _count("trials", args.trials, 1)
    _count("steps", args.steps, 1)
    _count("startup", args.startup, 0)
    _count("seeds_per_trial", args.seeds_per_trial, 1)
    _count("val_episodes", args.val_episodes, 1)
    _count("threads", args.threads, 1)
    if isinstance(args.seed, bool) or not isinstance(args.seed, int) or not 0 <= args.seed < 2**32:
        raise ValueError(f"seed must be an integer in [0, 2**32 - 1], got {args.seed!r}")
    if args.n_envs is not None:
        _count("n_envs", args.n_envs, 1)
    out = Path(args.out)
    if out.is_dir() and not (out / "study.db").is_file() and any(p.name != LOCK_NAME for p in out.iterdir()):
        raise ValueError(f"--out {str(out)!r} exists, is not empty and holds no study (study.db); choose a "
                         "new folder (the same folder resumes a study)")
    return check_output_dir("--out", out, overwrite=True)


def objective_of(validation_csv: str | Path) -> tuple[float, float, int]:
    """``(objective, score, lost)`` of a run's last validation row: the objective is the score."""
    rows = list(csv.DictReader(io.StringIO(Path(validation_csv).read_text())))
    if not rows:
        raise ValueError(f"{validation_csv} has no validation row")
    last = rows[-1]
    score, lost = float(last["score"]), int(float(last["lost"]))
    return score, score, lost


def best_file_text(algo: str, settings: dict[str, Any], header: str, steps: int | None = None) -> str:
    """The algorithm's hyperparameter file with ``settings`` in its single-follower entry (RL Zoo's form;
    the ``vfl_train`` block and the other entries as they are), ``n_timesteps`` the trials' ``steps``
    (when given), ``header`` as a leading comment.

    Each setting goes where the file keeps it: TD3's ``action_noise_std`` as the zoo's ``noise_type:
    normal`` and ``noise_std``, the precision reward's keys (which only ``vfl train`` builds) in the
    ``vfl_train`` block, the rest in the entry, so that ``rl_zoo3.train --conf-file`` reads the entry."""
    import yaml

    from agents.training.args import ENV_IDS
    from agents.training.precision import KEYS as PRECISION_KEYS
    from agents.training.zoo import default_hyperparams_path

    table = yaml.safe_load(default_hyperparams_path(algo).read_text())
    key = ENV_IDS["single"]
    entry = dict(table[key])
    rest = dict(settings)
    if "action_noise_std" in rest:
        entry["noise_type"] = "normal"
        entry["noise_std"] = float(rest.pop("action_noise_std"))
    ours = {**{k: entry.pop(k) for k in list(entry) if k in PRECISION_KEYS},
            **{k: rest.pop(k) for k in list(rest) if k in PRECISION_KEYS}}
    entry.update(rest)
    if steps is not None:
        entry["n_timesteps"] = int(steps)
    table[key] = entry
    if ours:
        block = dict(table.get("vfl_train") or {})
        block[key] = {**(block.get(key) or {}), **ours}
        table = {"vfl_train": block, **{k: v for k, v in table.items() if k != "vfl_train"}}
    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return comment + yaml.safe_dump(table, sort_keys=False, default_flow_style=None)


def _train_args(args: SearchArgs, number: int, settings: dict[str, Any], out: Path, seed: int | None = None):
    """The ``vfl train`` settings of trial ``number`` (``seed``: one of its training seeds; its run is
    ``trials/NNN``, or ``trials/NNN/seed-S`` with several seeds per trial)."""
    from agents.training.args import TrainArgs

    seed = args.seed if seed is None else seed
    folder = out / "trials" / f"{number:03d}"
    if args.seeds_per_trial > 1:
        folder = folder / f"seed-{seed}"
    return TrainArgs(algo=args.algo, seed=seed, total_timesteps=args.steps, n_envs=args.n_envs,
                     save_dir=str(folder), overwrite=True,
                     val_freq=args.steps, val_episodes=args.val_episodes, eval_seeds=0,
                     progress_bar=False, threads=args.threads, overrides=dict(settings))


def _rows(study) -> list[dict[str, Any]]:
    rows = []
    for t in study.trials:
        rows.append({"number": t.number, "state": t.state.name,
                     "objective": t.value if t.value is not None else "",
                     "score": t.user_attrs.get("score", ""), "lost": t.user_attrs.get("lost", ""),
                     "wall_s": t.user_attrs.get("wall_s", ""),
                     "settings": json.dumps(t.user_attrs.get("settings", {}), sort_keys=True)})
    return rows


def _write(study, args: SearchArgs, out: Path, command: str) -> dict[str, Any]:
    from agents.common.provenance import collect as collect_provenance

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=["number", "state", "objective", "score", "lost", "wall_s",
                                             "settings"], lineterminator="\n")
    writer.writeheader()
    writer.writerows(_rows(study))
    write_text(out / "trials.csv", buf.getvalue())
    done = [t for t in study.trials if t.value is not None]
    best = min(done, key=lambda t: (t.value, t.number)) if done else None
    summary = {"settings": asdict(args), "budget_env_steps": args.trials * args.steps * args.seeds_per_trial,
               "trials_done": len(done), "objective": "last validation score (training-side "
               "validation set; held-out cases never built)",
               "best": None if best is None else {
                   "number": best.number, "objective": best.value, "score": best.user_attrs["score"],
                   "lost": best.user_attrs["lost"], "settings": best.user_attrs["settings"],
                   "run": str(out / "trials" / f"{best.number:03d}"),
                   "runs": [_train_args(args, best.number, {}, out, seed).save_dir
                            for seed in range(args.seed, args.seed + args.seeds_per_trial)]},
               "command": command, "provenance": collect_provenance()}
    if best is not None:
        header = (f"vfl search: best of {len(done)} trials of {args.steps} env steps ({args.algo}, seed "
                  f"{args.seed}): trial {best.number}, validation score {best.user_attrs['score']:.4f}, "
                  f"lost {best.user_attrs['lost']}\n{command}")
        text = best_file_text(args.algo, best.user_attrs["settings"], header, args.steps)
        write_text(out / "best.yml", text)
    write_json(out / "search.json", summary)
    return summary


def main(args: SearchArgs, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) the study; returns the content of ``search.json``.  A second search on the
    same folder while one runs is refused (:func:`agents.common.lock.folder_lock`).
    """
    out = check_search_args(args)
    command = command or f"agents.training.search.main({args!r})"
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock("--out", out, "another vfl search"):
        return _study(args, out, command)


def _study(args: SearchArgs, out: Path, command: str) -> dict[str, Any]:
    """:func:`main`'s study, in the locked folder ``out``.

    (Over ~60 lines: the study's loop (check, resume, run a trial, write the files after each) in
    one place, so that an interrupted study resumes where this says.)
    """
    import optuna

    from agents.training.train import main as train

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{(out / 'study.db').resolve()}"
    others = [n for n in optuna.study.get_all_study_names(storage) if n != f"vfl-{args.algo}"]
    if others:  # its trial folders would be overwritten by this algorithm's trials
        raise ValueError(f"--out {str(out)!r} holds a study of another algorithm ({', '.join(others)}); use "
                         "another --out folder")
    study = optuna.create_study(study_name=f"vfl-{args.algo}", storage=storage, direction="minimize",
                                load_if_exists=True)
    # a resumed study's sampler is seeded past the draws it made, so that it does not repeat them
    study.sampler = optuna.samplers.TPESampler(seed=args.seed + len(study.trials),
                                               n_startup_trials=args.startup)
    stored = {k: study.user_attrs.get(k, _STUDY_DEFAULTS.get(k)) for k in _STUDY_KEYS}
    wanted = {k: getattr(args, k) for k in _STUDY_KEYS}
    if study.user_attrs and stored != wanted:
        changed = {k: (stored[k], wanted[k]) for k in _STUDY_KEYS if stored[k] != wanted[k]}
        raise ValueError(f"--out {str(out)!r} holds a study with other settings (stored, given): {changed}; "
                         "use another --out folder")
    for k, v in wanted.items():
        study.set_user_attr(k, v)
    for t in study.trials:  # an interrupted trial runs again, with its settings
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
            if t.params:
                study.enqueue_trial(t.params)

    def objective(trial) -> float:
        settings = SPACES[args.algo](trial)
        trial.set_user_attr("settings", settings)
        start = time.perf_counter()
        scores, lost = [], 0
        for seed in range(args.seed, args.seed + args.seeds_per_trial):
            run = _train_args(args, trial.number, settings, out, seed)
            train(run)
            _, one, one_lost = objective_of(Path(run.save_dir) / "validation.csv")
            scores.append(one)
            lost += one_lost
        value = score = float(sum(scores) / len(scores))
        trial.set_user_attr("score", score)
        trial.set_user_attr("scores", scores)
        trial.set_user_attr("lost", lost)
        trial.set_user_attr("wall_s", round(time.perf_counter() - start, 1))
        if args.progress:
            print(f"trial {trial.number}: objective {value:.4f} (score {score:.4f}, lost {lost}) "
                  f"{settings}", file=sys.stderr, flush=True)
        return value

    def after(study, _trial) -> None:
        _write(study, args, out, command)

    remaining = args.trials - sum(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    if remaining > 0:
        study.optimize(objective, n_trials=remaining, callbacks=[after], catch=())
    summary = _write(study, args, out, command)
    if not math.isfinite(float((summary["best"] or {}).get("objective", math.nan))):
        raise ValueError("no trial finished")
    return summary


def report(out: str | Path) -> str:
    """A markdown table of a study folder's trials (``trials.csv``, ``search.json``), best first; no
    training (``vfl search --report OUT``)."""
    out = Path(out)
    if not (out / "trials.csv").is_file() or not (out / "search.json").is_file():
        raise ValueError(f"--report {str(out)!r} holds no study (no trials.csv and search.json)")
    summary = json.loads((out / "search.json").read_text())
    rows = [r for r in csv.DictReader(io.StringIO((out / "trials.csv").read_text())) if r["objective"]]
    rows.sort(key=lambda r: (float(r["objective"]), int(r["number"])))
    s = summary["settings"]
    keys = sorted({k for r in rows for k in json.loads(r["settings"])})
    k = int(s.get("seeds_per_trial", 1))
    seeds = (f"training seed and sampler seed {s['seed']}" if k == 1 else
             f"{k} training seeds per trial ({s['seed']}..{s['seed'] + k - 1}), the objective their mean; "
             f"sampler seed {s['seed']}")
    lines = [f"{plural(len(rows), 'trial')} of {s['steps']:,} env steps {'each' if k == 1 else 'per seed'} "
             f"({s['algo'].upper()}, {seeds}, TPE after {s['startup']} random trials; "
             f"{len(rows) * s['steps'] * k:,} env steps spent of the {summary['budget_env_steps']:,} "
             "planned). "
             "Objective: the training-side validation score "
             f"of the last model ({s['val_episodes']} scenarios, noise-free and 1 px; mean RMS; lost: "
             "validation episodes that ended early); best first:", "",
             "| trial | objective | validation score | lost | " + " | ".join(keys) + " |",
             "|---:|---:|---:|---:|" + "---|" * len(keys)]
    for r in rows:
        settings = json.loads(r["settings"])
        lines.append(f"| {r['number']} | {float(r['objective']):.4f} | {float(r['score']):.4f} "
                     f"| {r['lost']} | " + " | ".join(str(settings.get(k, "")) for k in keys) + " |")
    return "\n".join(lines) + "\n"
