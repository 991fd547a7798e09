"""Train a learned follower with Stable-Baselines3 (PPO, SAC, TD3): ``vfl train``, ``main(TrainArgs())``.

Single follower (``env="single"``): :class:`agents.training.scenario_env.ScenarioVecEnv`, groups of
:class:`vfl_env.FollowTheLeaderVectorEnv`, each group one scenario of the training distribution
(:func:`agents.benchmark.distribution.sample_scenarios`: random leaders, slots over the annulus, ``dt``,
noise, dropout), re-drawn every ``redraw_every`` rollouts (hyperparameter block ``scenarios``).
N followers (``env="formation"``): one :class:`vfl_env.FormationVectorEnv` per training group (B copies
x N followers in one batch), one group per scenario of the same distribution (copies per group: the
``scenarios`` block's ``envs_per_group``, else 1), drawn once per run, the scenario's slot spread over
the formation as the benchmark spreads it (:func:`agents.training.build.formation_scenarios`), with
parameter sharing through :class:`agents.training.vec.FormationVectorAdapter` (a slot per copy and
follower).

Wrappers, bottom to top: adapter -> ``VecMonitor`` (raw episode returns) ->
:class:`agents.training.shaping.VecRewardShaping` (hyperparameters ``action_rate_weight`` and
``failure_penalty``; none in eval envs) -> :class:`agents.policies.features.VecFeatures` (hyperparameter
``features``) -> :class:`agents.policies.history.VecHistory` (the last ``history`` observations and actions)
-> ``VecNormalize`` (of that history vector; rewards too unless the hyperparameters say otherwise;
outermost, so that off-policy replay buffers store the raw vectors).  Hyperparameters come from
RL-Zoo-style files ``agents/hyperparams/{algo}.yml`` keyed by env id.

By default the training distribution uses only :class:`~vfl_env.sim.maneuvers.RandomManeuver`
leaders; ``maneuvers`` (with ``maneuver_weights``) sets a mix of leaders instead, ``random`` being
that random leader, drawn by weight per scenario (with ``env="formation"`` too: one scenario per group
of copies, :func:`agents.training.build.formation_scenarios`; :func:`~agents.training.args.training_mix`).
The named maneuvers :data:`HELD_OUT` (``paper``, ``weave``, ``figure_eight``, ``stop_and_go``) and the
held-out slots (:data:`agents.benchmark.distribution.HELD_OUT_SLOTS`) are never seen in training
(:func:`agents.benchmark.distribution.check_training` guards every training config).  The eval
callback scores the held-out maneuvers for monitoring only: the model saved is the last one, not the
best on the held-out set.  At the end, unless ``eval_seeds=0``, the summary gets the held-out score
(:mod:`agents.training.score`): the model and the tuned baseline ``observer-tuned`` on the held-out
maneuvers x slots, noise-free and at 1 px (``held_out.json`` in ``save_dir``).

Output in ``save_dir``: ``model.zip`` (it carries ``vfl_meta``: observation names, history length and
the settings an env must match), ``vecnormalize.pkl``, ``train_args.json``, ``checkpoints/`` and
``eval/evaluations.npz`` when enabled, ``logs/progress.csv`` (SB3's logger; a resumed run goes on in
``logs/progress_from_<N>.csv``), ``tb/`` with TensorBoard, ``held_out.json`` (the held-out score).
An existing non-empty ``save_dir`` is refused unless ``overwrite``, which, once every setting has been
checked and just before training, removes the files of an earlier run that this module writes
(:data:`~agents.training.resume.RUN_FILES`; others, such as a user's notes, stay); nothing is created
in ``save_dir`` before that point, so a refused run leaves no folder behind.  The model, the normaliser
and ``train_args.json`` are written atomically (:mod:`agents.common.paths`).  ``train_args.json`` is
written first (``summary: null`` until the end); ``resume=DIR`` continues such a run from its newest
checkpoint to its total with ``reset_num_timesteps=False``, and refuses any other setting that
differs from the stored one (:func:`~agents.training.resume.check_resume`; only ``progress_bar`` and
``verbose`` may change).
Checkpoints are taken at rollout boundaries and hold, besides the model and the VecNormalize
statistics, the RNG states, the state of every env layer, the callbacks' counters and an off-policy
replay buffer (:mod:`agents.training.checkpoints`), so a resumed run ends with exactly the parameters of the
uninterrupted one (PPO, SAC and TD3, single and formation; not with gSDE).  The same ``seed`` gives
identical parameters (CPU, same ``threads``).

The parts: :mod:`agents.training.args` (the settings and their checks), :mod:`agents.training.build`
(envs, model, logger, callbacks), :mod:`agents.training.resume` (the run folder, checkpoint discovery
and the resume checks); :func:`main` here runs them in order.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from agents.benchmark.distribution import TRAIN_GROUPS
from agents.common.lock import folder_lock
from agents.common.paths import atomic_path, write_json
from agents.common.provenance import collect as collect_provenance
from agents.training import build
from agents.training.args import ALGOS, ENV_IDS, HELD_OUT, TrainArgs, check_args, training_mix
from agents.training.build import make_eval_env, make_train_env, obs_config, scenario_layout
from agents.training.resume import (
    RESUME_MAY_CHANGE,
    RUN_FILES,
    Checkpoint,
    check_resume,
    remove_previous_run,
    restore_callbacks,
    resumed,
)
from agents.training.zoo import default_hyperparams_path, load_hyperparams

__all__ = ["TrainArgs", "main", "TRAIN_GROUPS", "HELD_OUT", "ENV_IDS", "ALGOS", "load_hyperparams",
           "make_train_env", "make_eval_env", "obs_config", "RUN_FILES", "RESUME_MAY_CHANGE",
           "check_resume", "remove_previous_run", "default_hyperparams_path", "scenario_layout",
           "training_mix", "planned_timesteps"]


def main(args: TrainArgs) -> dict[str, Any]:
    """Train, save to ``args.save_dir``; returns a summary (paths, steps, wall time).  With
    ``args.resume``, continue that run from its latest checkpoint to its total."""
    check_args(args)
    folder = Path(args.resume or args.save_dir)
    exists = folder.is_dir()  # a run folder another vfl train may be writing: locked before any work
    with contextlib.ExitStack() as held:
        if exists:
            held.enter_context(folder_lock("--resume" if args.resume else "--save-dir", folder,
                                           "another vfl train"))
        return _train(args, held, locked=exists)


def _train(args: TrainArgs, held: contextlib.ExitStack, locked: bool) -> dict[str, Any]:
    """:func:`main` with ``save_dir``'s lock held when it existed; a new ``save_dir`` is locked as it is
    created."""
    checkpoint = None
    if args.resume is not None:
        args, checkpoint = resumed(args)
    import torch

    torch.set_num_threads(args.threads)
    s = build.setup(args, checkpoint)
    state = None
    if checkpoint is None:
        model = build.new_model(args, s)
    else:
        model, state = build.load_model(args, s, checkpoint)
    save = Path(args.save_dir)  # created only once every setting has been accepted
    if checkpoint is None:  # the settings before any step, so that an interrupted run can be resumed
        if not locked:  # a new folder: locked as it is made, before anything is written in it
            save.mkdir(parents=True, exist_ok=True)
            held.enter_context(folder_lock("--save-dir", save, "another vfl train"))
        if args.overwrite:
            remove_previous_run(save)
        _write_args(save, args, None)
    build.attach_logger(model, args, s, save, resumed=checkpoint is not None)
    callbacks = build.make_callbacks(args, s, save)
    done = int(model.num_timesteps) if checkpoint is not None else 0
    if state is not None:  # last before learn: nothing may draw from the restored generators
        restore_callbacks(model, state, checkpoint, callbacks, save, s.venv.num_envs)
    _say_rounding(model, s.total, done)
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=max(s.total - done, 0), callback=callbacks.as_list(),
                    progress_bar=args.progress_bar, reset_num_timesteps=checkpoint is None)
    finally:  # logs/progress.csv complete and closed, also when the run is interrupted
        model.logger.close()
    summary = _save(model, s, save, args, time.perf_counter() - start, checkpoint)
    s.venv.close()
    callbacks.close()
    if args.eval_seeds:
        from agents.training.score import held_out_score

        summary["held_out"] = held_out_score(
            save, seeds=args.eval_seeds, noise_levels=tuple(args.eval_noise),
            n_followers=args.n_followers if args.env == "formation" else 1, formation=args.formation,
            max_steps=args.eval_max_steps, progress=args.progress_bar)
    _write_args(save, args, summary)
    return summary


def _write_args(save: Path, args: TrainArgs, summary: dict[str, Any] | None) -> None:
    """``train_args.json``: the settings (``resume`` rebuilds the run from them) and the summary."""
    save.mkdir(parents=True, exist_ok=True)
    write_json(save / "train_args.json", {"args": dataclasses.asdict(args), "summary": summary}, indent=2)


def _save(model, s: build.Setup, save: Path, args: TrainArgs, wall: float,
          checkpoint: Checkpoint | None) -> dict[str, Any]:
    """Write ``model.zip`` and ``vecnormalize.pkl`` atomically; the run's summary."""
    with atomic_path(save / "model.zip") as tmp:
        model.save(tmp)
    normalize = s.venv if hasattr(s.venv, "obs_rms") else None
    if normalize is not None:
        with atomic_path(save / "vecnormalize.pkl") as tmp:
            normalize.save(str(tmp))
    return {
        "model": str(save / "model.zip"),
        "vecnormalize": str(save / "vecnormalize.pkl") if normalize is not None else None,
        "algo": args.algo,
        "env": args.env,
        "seed": args.seed,
        "total_timesteps": int(model.num_timesteps),
        "n_envs": s.n_envs,
        "history": s.history,
        "wall_time_s": round(wall, 1),
        "torch_threads": args.threads,
        "resumed_from": str(checkpoint.model) if checkpoint is not None else None,
        "provenance": collect_provenance(),
    }


def planned_timesteps(model, total: int, done: int = 0) -> tuple[int, str]:
    """``(env steps, why)``: what ``model.learn`` to ``total`` from ``done`` takes.  SB3 stops after the
    rollout that reaches ``total``: on-policy whole rollouts of ``n_steps`` per env, off-policy
    ``train_freq`` steps per env (counted in episodes, it cannot be known: ``total``)."""
    n_envs = int(model.n_envs)
    n_steps = getattr(model, "n_steps", None)
    if n_steps is not None:
        chunk = int(n_steps) * n_envs
        why = f"whole rollouts of n_steps {n_steps} x {n_envs} envs = {chunk:,} steps"
    else:
        freq = getattr(model, "train_freq", None)
        every, unit = (freq.frequency, getattr(freq.unit, "value", freq.unit)) if hasattr(freq, "frequency") \
            else (freq, "step")
        if not isinstance(every, int) or unit != "step":
            return total, ""
        chunk = every * n_envs
        why = f"train_freq {every} step{'s' if every != 1 else ''} x {n_envs} envs = {chunk:,} steps a round"
    if total <= done:
        return done, why
    return done + -(-(total - done) // chunk) * chunk, why


def _say_rounding(model, total: int, done: int) -> None:
    """One stderr line before training when SB3 will take more steps than asked for."""
    planned, why = planned_timesteps(model, total, done)
    if planned != max(total, done):
        print(f"vfl train: total_timesteps {total:,} rounds up to {planned:,} env steps ({why}); a "
              f"progress bar ends at {planned:,}/{total:,}", file=sys.stderr)
