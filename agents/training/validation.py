"""A training-side validation score: a fixed set of training-distribution scenarios, scored during training.

The held-out sets (:data:`agents.benchmark.distribution.HELD_OUT_MANEUVERS` x
:data:`~agents.benchmark.distribution.HELD_OUT_SLOTS`) are the test: choosing a checkpoint, a budget or a
recipe on them leaks the test into the model. This module gives the score to choose with instead:
``episodes`` scenarios of the TRAINING distribution
(:func:`agents.benchmark.distribution.sample_scenarios` with seed :data:`VALIDATION_SEED`, the mix of the
run), each config checked by :func:`agents.benchmark.distribution.check_training` (no held-out maneuver
or slot), and each scored as the benchmark scores (as :func:`agents.benchmark.harness.run`, but every
episode in one batched rollout: deterministic actions, the image-plane RMS error ``|p - p*|`` over the
whole 30 s episode, marker dropout 0) once noise-free and once at 1 px. The scenario keeps its leader,
slot, ``dt`` and start spread; episode ``i`` is reset with seed ``EPISODE_SEED + i`` at every evaluation
(the same leader trajectory, start and noise each time).

Training draw ``d`` of a run seeded ``s`` uses ``sample_scenarios(groups, seed=s * 1_000_000 + d)``
(:mod:`agents.training.scenario_env`); :func:`check_disjoint` refuses a validation seed that any draw of
the run uses (:data:`VALIDATION_SEED` = 999_999 would be draw 999_999 of seed 0: about 3e9 rollouts
away).

:class:`ValidationCallback` scores the model in training at the first rollout start at or past every
multiple of ``every`` env steps (the parameters a checkpoint at that step holds) and at the end, with the
training normaliser's statistics at that moment (read, not updated). It writes ``validation.csv``
(``env_steps, rms_noise0, rms_noise1, lost, score, best, wall_s`` and what drifts: the policy's
``log_std``, the std of the normalised return and of the slot-error inputs), logs ``validation/*`` to
SB3's logger, and keeps the best model so far in ``best/`` (``model.zip``, ``vecnormalize.pkl``,
``best.json``; loadable as ``sb3:SAVE_DIR/best``) and one line per episode in
``validation_episodes.csv``. Best: fewest lost episodes, then the lowest ``score`` (the mean of the per-
noise mean RMS), the earlier step on a tie. Scoring uses no global random generator, so a run with
validation trains exactly as one without.

``python -m agents.training.validation RUN`` scores the checkpoints and the last model of a finished run
the same way (a run trained without ``--val-freq``, such as a ``--env formation`` run: its follower is
scored alone on the single follower's validation set) and writes ``RUN/validation.csv``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.benchmark.distribution import Scenario, check_training, sample_scenarios
from agents.common.paths import atomic_path, write_text

__all__ = ["VALIDATION_SEED", "EPISODE_SEED", "NOISE_LEVELS", "validation_scenarios", "check_disjoint",
           "validation_configs", "score_policy", "ValidationCallback", "score_checkpoints", "COLUMNS"]

#: ``sample_scenarios`` seed of the validation set (no training draw of a run uses it: check_disjoint)
VALIDATION_SEED = 999_999
#: env reset seed of validation episode i: EPISODE_SEED + i
EPISODE_SEED = 7_000_000
#: the benchmark's noise levels (px)
NOISE_LEVELS = (0.0, 1.0)
#: the first columns of validation.csv
COLUMNS = ("env_steps", "rms_noise0", "rms_noise1", "lost", "score", "best", "wall_s",
           "median_noise0", "median_noise1", "log_std_v", "log_std_w", "ret_std", "obs_err_std")


def _count(name: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_disjoint(seed: int, run_seed: int, draws: int) -> None:
    """``ValueError`` if validation seed ``seed`` is one of the run's training draws
    ``run_seed * 1_000_000 + d``, ``d = 0 .. draws``."""
    from agents.training.scenario_env import draw_seed

    d = int(seed) - draw_seed(run_seed, 0)
    if 0 <= d <= int(draws):
        raise ValueError(f"validation seed {seed} is training draw {d} of run seed {run_seed} (draws 0.."
                         f"{draws}); pick a validation seed no training draw uses")


def validation_scenarios(episodes: int, seed: int = VALIDATION_SEED, maneuvers: Any = None,
                         weights: Any = None) -> list[Scenario]:
    """The ``episodes`` validation scenarios: training-distribution draws (the mix ``maneuvers`` and
    ``weights`` of the run; None: the random leader), each passing :func:`check_training`."""
    scenarios = sample_scenarios(_count("episodes", episodes), seed=seed, maneuvers=maneuvers,
                                 weights=weights)
    for s in scenarios:
        check_training(s.config())
    return scenarios


def validation_configs(scenarios: list[Scenario], noise_std: float,
                       obs_config: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """The env configs of the validation episodes at one noise level: the scenario's leader, slot,
    ``dt`` and start spread, dropout 0, the given pixel noise; each passes :func:`check_training`."""
    out = []
    for s in scenarios:
        config = {**s.config(), "noise_std": float(noise_std), "dropout": 0.0, **(obs_config or {})}
        check_training(config)
        out.append(config)
    return out


def _rollout(policy: Any, configs: list[dict[str, Any]], seeds: list[int]) -> tuple[list[float], list[bool]]:
    """One episode per config (env reset with its seed), all in one batched rollout
    (:func:`agents.common.rollout.rollout`: one ``policy.predict`` per step for every episode); per
    episode the RMS of the image-plane error over its samples, the reset's included
    (:func:`agents.benchmark.metrics.rms`, as :func:`agents.benchmark.harness.run`), and whether it
    ended before its horizon."""
    from agents.common.end_reason import end_reason_name
    from agents.common.rollout import Group, rollout

    episodes = rollout(policy, [Group(dict(c), [int(s)]) for c, s in zip(configs, seeds)],
                       record=("formation_error",))
    rms, lost = [], []
    for ep in episodes:
        k = int(ep.steps[0, 0])
        error = ep.series["formation_error"][0, : k + 1, 0]
        rms.append(float(np.sqrt(np.mean(error**2))))
        lost.append(bool(k < ep.horizon or end_reason_name(ep.end_reason[0, 0]) != ""))
    return rms, lost


def score_policy(policy: Any, scenarios: list[Scenario], noise_levels=NOISE_LEVELS,
                 obs_config: dict[str, Any] | None = None) -> dict[str, Any]:
    """``{"rms": {noise: mean RMS over the episodes}, "median": {noise: median}, "lost": episodes ended
    early (all noise levels), "score": mean of the per-noise means, "episodes": per-episode RMS,
    "episode_lost": per-episode flags}`` of ``policy`` (SB3's ``predict`` on ``(B, D)`` batches, with
    ``state`` and ``episode_start`` as :class:`agents.policies.sb3.SB3Policy` takes them) on ``scenarios``:
    every episode of every noise level in one batched rollout (:func:`_rollout`)."""
    configs, seeds, which = [], [], []
    for noise in noise_levels:
        for i, config in enumerate(validation_configs(scenarios, noise, obs_config)):
            configs.append(config)
            seeds.append(EPISODE_SEED + i)
            which.append(float(noise))
    rms, lost = _rollout(policy, configs, seeds)
    per = {float(n): [r for r, w in zip(rms, which) if w == float(n)] for n in noise_levels}
    means = {n: float(np.mean(v)) for n, v in per.items()}
    return {"rms": means, "median": {n: float(np.median(v)) for n, v in per.items()}, "lost": int(sum(lost)),
            "score": float(np.mean(list(means.values()))), "episodes": rms, "episode_lost": lost}


def _drift(model: Any, venv: Any) -> dict[str, float]:
    """What may drift during training: the Gaussian policy's log_std, the std of the normalised return
    and the mean std of the newest frame's slot-error inputs (entries 5, 6 with slot_error features)."""
    out = {"log_std_v": math.nan, "log_std_w": math.nan, "ret_std": math.nan, "obs_err_std": math.nan}
    log_std = getattr(model.policy, "log_std", None)
    if log_std is not None:
        values = log_std.detach().cpu().numpy().ravel()
        out["log_std_v"], out["log_std_w"] = float(values[0]), float(values[-1])
    if venv is not None and getattr(venv, "ret_rms", None) is not None:
        out["ret_std"] = float(np.sqrt(venv.ret_rms.var))
    if venv is not None and getattr(venv, "obs_rms", None) is not None and np.size(venv.obs_rms.var) > 6:
        out["obs_err_std"] = float(np.mean(np.sqrt(np.ravel(venv.obs_rms.var)[5:7])))
    return out


def _better(row: dict[str, Any], best: dict[str, Any] | None) -> bool:
    return best is None or (row["lost"], row["score"]) < (best["lost"], best["score"])


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{row[k]:.6g}" if isinstance(row[k], float) else row[k]) for k in COLUMNS})
    return buf.getvalue()


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a validation.csv (numbers as numbers)."""
    rows = []
    with open(path, newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                row[k] = int(v) if k in ("env_steps", "lost", "best") else float(v)
            rows.append(row)
    return rows


class ValidationCallback(BaseCallback):
    """Score the model on the validation scenarios every ``every`` env steps (see the module docstring);
    ``save_dir``: the run folder (``validation.csv``, ``best/``); ``meta``: the model's ``vfl_meta``
    (the in-memory policy is built like a saved one)."""

    def __init__(self, every: int, save_dir: str | Path, scenarios: list[Scenario],
                 obs_config: dict[str, Any] | None = None, noise_levels=NOISE_LEVELS):
        super().__init__()
        self.every = _count("val_freq", every)
        self.save_dir = Path(save_dir)
        self.scenarios = list(scenarios)
        self.obs_config = dict(obs_config or {})
        if tuple(float(n) for n in noise_levels) != NOISE_LEVELS:
            raise ValueError(f"noise_levels must be {NOISE_LEVELS} (the columns of validation.csv), "
                             f"got {noise_levels!r}")
        self.noise_levels = NOISE_LEVELS
        self.rows: list[dict[str, Any]] = []
        self.best: dict[str, Any] | None = None
        self.due: int | None = None
        self._start = time.perf_counter()

    # ------------------------------------------------------------------ resume
    def restore(self, done: int) -> None:
        """A resumed run: the rows of ``validation.csv`` up to ``done`` steps, and the best among them."""
        path = self.save_dir / "validation.csv"
        if not path.is_file():
            return
        self.rows = [r for r in read_rows(path) if r["env_steps"] <= done]
        for row in self.rows:
            if _better(row, self.best):
                self.best = row

    # ------------------------------------------------------------------ SB3 hooks
    def _on_training_start(self) -> None:
        self.due = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self.due:
            self.due = (self.num_timesteps // self.every + 1) * self.every
            self.validate()

    def _on_training_end(self) -> None:
        if not self.rows or self.rows[-1]["env_steps"] < self.num_timesteps:
            self.validate()

    # ------------------------------------------------------------------ the score
    def policy(self):
        """The model in training as a policy (its history, features and the normaliser's statistics now)."""
        from agents.policies.sb3 import SB3Policy

        normalize = self.model.get_vec_normalize_env()
        return SB3Policy(self.model, normalize, path="<in training>")

    def validate(self) -> dict[str, Any]:
        result = score_policy(self.policy(), self.scenarios, self.noise_levels, self.obs_config)
        row = {"env_steps": int(self.num_timesteps), "rms_noise0": result["rms"][0.0],
               "rms_noise1": result["rms"][1.0], "lost": result["lost"], "score": result["score"],
               "best": 0, "wall_s": round(time.perf_counter() - self._start, 1),
               "median_noise0": result["median"][0.0], "median_noise1": result["median"][1.0],
               **_drift(self.model, self.model.get_vec_normalize_env())}
        if _better(row, self.best):
            row["best"] = 1
            self.best = row
            self._save_best(row)
        self.rows.append(row)
        write_text(self.save_dir / "validation.csv", _csv_text(self.rows))
        self._append_episodes(row["env_steps"], result)
        for key in ("rms_noise0", "rms_noise1", "lost", "score"):
            self.logger.record(f"validation/{key}", row[key])
        return row

    def _append_episodes(self, steps: int, result: dict[str, Any]) -> None:
        """One line per episode in ``validation_episodes.csv`` (for robust statistics: median, IQM)."""
        path = self.save_dir / "validation_episodes.csv"
        old = path.read_text() if path.is_file() else EPISODES_HEADER + "\n"
        keep = [line for line in old.splitlines()[1:] if int(line.split(",")[0]) < steps]  # a resumed run
        new = episode_lines(steps, result, len(self.scenarios), self.noise_levels)
        write_text(path, "\n".join([old.splitlines()[0], *keep, *new]) + "\n")

    def _save_best(self, row: dict[str, Any]) -> None:
        best = self.save_dir / "best"
        normalize = self.model.get_vec_normalize_env()
        if normalize is not None:
            with atomic_path(best / "vecnormalize.pkl") as tmp:
                normalize.save(str(tmp))
        with atomic_path(best / "model.zip") as tmp:
            self.model.save(tmp)
        record = {k: row[k] for k in COLUMNS if k != "best"}
        write_text(best / "best.json", json.dumps(record, indent=2) + "\n")


# ---------------------------------------------------------------------- a finished run's checkpoints
#: the header of ``validation_episodes.csv``
EPISODES_HEADER = "env_steps,noise_std,episode,rms,lost"


def episode_lines(steps: int, result: dict[str, Any], n: int, noise_levels) -> list[str]:
    """The ``validation_episodes.csv`` lines of one scoring (``result`` of :func:`score_policy` over ``n``
    scenarios at each of ``noise_levels``)."""
    return [f"{steps},{noise_levels[j // n]:g},{j % n},{r:.6g},{int(lost)}"
            for j, (r, lost) in enumerate(zip(result["episodes"], result["episode_lost"]))]


def score_checkpoints(run: str | Path, episodes: int = 16, seed: int = VALIDATION_SEED,
                      out: str = "validation.csv") -> list[dict[str, Any]]:
    """Score every checkpoint of the ``vfl train`` run in ``run`` on the validation set (the run's mix and
    observation settings from its train_args.json), and last the run's own model (``model.zip``, at its
    ``total_timesteps``) when the run has finished, so that the last row is the model the run ships, as
    the callback's; writes ``run/out`` (``best`` marks a new best; no ``best/`` folder) and, one line per
    episode as the callback does, ``run/validation_episodes.csv`` (``OUT_episodes.csv`` for another
    ``out``), and returns the rows."""
    import re

    from agents.policies.sb3 import SB3Policy, _load_model, _load_normalizer
    from agents.training.checkpoints import checkpoint_files

    run = Path(run)
    stored = json.loads((run / "train_args.json").read_text())
    args = stored["args"]
    maneuvers = args.get("maneuvers")
    mix = None if maneuvers in (None, ["random"]) else maneuvers
    scenarios = validation_scenarios(episodes, seed, mix, args.get("maneuver_weights") if mix else None)
    obs_config = {"sensing": args["sensing"], "leader_velocity": args["leader_velocity"]}
    steps = sorted(int(m.group(1)) for p in (run / "checkpoints").glob("model_*_steps.zip")
                   if (m := re.fullmatch(r"model_(\d+)_steps\.zip", p.name)))
    final = int((stored.get("summary") or {}).get("total_timesteps") or 0)  # model.zip of a finished run
    models = [(n, checkpoint_files(run / "checkpoints", n)) for n in steps if n != final]
    if final and (run / "model.zip").is_file():
        models.append((final, {"model": run / "model.zip", "vecnormalize": run / "vecnormalize.pkl"}))
    rows, best, lines = [], None, []
    for n, files in models:
        model = _load_model(files["model"])
        norm = _load_normalizer(files["vecnormalize"]) if files["vecnormalize"].is_file() else None
        start = time.perf_counter()
        policy = SB3Policy(model, norm, str(files["model"]))
        result = score_policy(policy, scenarios, NOISE_LEVELS, obs_config)
        row = {"env_steps": n, "rms_noise0": result["rms"][0.0], "rms_noise1": result["rms"][1.0],
               "lost": result["lost"], "score": result["score"], "best": 0,
               "wall_s": round(time.perf_counter() - start, 1), "median_noise0": result["median"][0.0],
               "median_noise1": result["median"][1.0], **_drift(model, norm)}
        if _better(row, best):
            row["best"], best = 1, row
        rows.append(row)
        lines += episode_lines(n, result, len(scenarios), NOISE_LEVELS)
        print(f"{n:>9d}  noise-free {row['rms_noise0']:.4f}  1 px {row['rms_noise1']:.4f}  "
              f"lost {row['lost']}", flush=True)
    write_text(run / out, _csv_text(rows))
    episodes = "validation_episodes.csv" if out == "validation.csv" else f"{Path(out).stem}_episodes.csv"
    write_text(run / episodes, "\n".join([EPISODES_HEADER, *lines]) + "\n")
    return rows


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="score a vfl train run's checkpoints on the validation set")
    parser.add_argument("run")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default="validation.csv", help="file name in RUN (default %(default)s)")
    ns = parser.parse_args()
    import torch

    torch.set_num_threads(ns.threads)
    score_checkpoints(ns.run, ns.episodes, out=ns.out)
