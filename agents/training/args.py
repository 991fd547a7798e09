"""The settings of one ``vfl train`` run with Stable-Baselines3 (:class:`TrainArgs`) and their checks.

:func:`check_args` refuses a bad setting with a ``ValueError`` naming it, its value and what is
allowed, before any work; :func:`training_mix` resolves the leaders' mix.  What the settings build is
:mod:`agents.training.build`; how a run resumes, :mod:`agents.training.resume`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark.distribution import HELD_OUT_MANEUVERS
from agents.common.paths import check_output_dir

__all__ = ["TrainArgs", "ALGOS", "ENV_IDS", "HELD_OUT", "check_args", "training_mix"]

#: ``ppo_lstm`` is sb3-contrib's RecurrentPPO (RL Zoo's name for it)
ALGOS = ("ppo", "sac", "td3", "ppo_lstm")
#: hyperparameter-file keys of the two env kinds
ENV_IDS = {"single": "vfl_env/FollowTheLeader-v1", "formation": "vfl_env/formation_v1"}
#: the named maneuvers kept out of training (evaluation only):
#: :data:`agents.benchmark.distribution.HELD_OUT_MANEUVERS`
HELD_OUT = HELD_OUT_MANEUVERS


@dataclass
class TrainArgs:
    """Settings of one training run (``vfl train --help`` lists the same, as flags)."""

    algo: str = "ppo"
    """Algorithm: ``ppo``, ``sac`` or ``td3``."""
    env: str = "single"
    """``single`` (one follower) or ``formation`` (N followers, parameter sharing)."""
    total_timesteps: int | None = None
    """Environment steps (summed over envs and agents); None: ``n_timesteps`` of the hyperparameters."""
    seed: int = 0
    """Seeds torch, numpy, the envs (env j: seed + j) and the algorithm; same seed, same parameters."""
    hyperparams: str | None = None
    """RL-Zoo-style YAML file; None: ``agents/hyperparams/{algo}.yml``."""
    n_envs: int | None = None
    """Parallel envs (copies for ``formation``); None: ``n_envs`` of the hyperparameters."""
    history: int | None = None
    """Frames of observation and action history the policy sees; None: from the hyperparameters."""
    sensing: str = "pose"
    """Observation kind: ``pose``, ``position`` or ``panoramic``."""
    leader_velocity: str = "hidden"
    """``hidden`` (vision only) or ``known`` (the leader's v, w in the observation)."""
    n_followers: int = 3
    """Followers per copy for ``env="formation"``."""
    formation: str = "chain"
    """Formation for ``env="formation"``: ``chain`` or ``wedge``."""
    maneuvers: tuple[str, ...] = ("random",)
    """The leaders of the training distribution, one drawn per scenario (per training group with
    ``env="formation"``): ``random`` (the random leader of :mod:`agents.benchmark.distribution`),
    built-in names other than the held-out ones (``straight``, ``circle``), ``module:function``
    (anything :func:`agents.benchmark.harness.resolve_maneuver` takes); give strings, so that
    ``--resume`` can rebuild them."""
    maneuver_weights: tuple[float, ...] | None = None
    """One positive weight per maneuver (None: equal); a scenario's leader is drawn by weight."""
    gap: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Domain randomisation over the reality gap: env keyword -> ``(low, high)``, each drawn uniformly
    per scenario (:func:`agents.benchmark.distribution.check_gap`; integers for the latency keywords),
    e.g. ``{"latency_steps": (0, 4), "actuator_tau": (0, 0.3)}``; ``{}``: none.  ``env="single"`` only."""
    save_dir: str = "runs/train"
    """Where the model, normalisation statistics, checkpoints and logs go."""
    checkpoint_freq: int = 0
    """Save a checkpoint at the first rollout boundary at or past every multiple of this many env steps,
    and at the end (0: none); :mod:`agents.training.checkpoints` says what one holds."""
    eval_freq: int = 0
    """Score the held-out maneuvers every this many env steps (0: never); logged, not used to pick."""
    eval_episodes: int = 4
    """Episodes per evaluation (spread over the held-out maneuvers)."""
    eval_seeds: int = 5
    """Seeds of the held-out score at the end (:mod:`agents.training.score`: the model and the tuned
    baseline on the held-out maneuvers x slots); 0: no score."""
    eval_noise: tuple[float, ...] = (0.0, 1.0)
    """Pixel noise levels (px) of that score."""
    eval_max_steps: int | None = None
    """Episode length of that score; None: the env's (30 s)."""
    val_freq: int = 0
    """Score the training-side validation set (:mod:`agents.training.validation`) every this many env
    steps and keep the best model in ``save_dir/best`` (0: never); single follower only."""
    val_episodes: int = 16
    """Validation scenarios (each scored noise-free and at 1 px)."""
    tensorboard: bool = False
    """Write TensorBoard logs to ``save_dir/tb``."""
    progress_bar: bool = True
    """Show a progress bar (tqdm + rich)."""
    threads: int = 1
    """torch CPU threads (the env runs in the same process)."""
    verbose: int = 0
    """SB3 verbosity (0 silent, 1 info)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Algorithm keyword arguments that replace the file's (e.g. ``{"learning_rate": 1e-3}``); numbers
    finite (``train_args.json`` stores them for ``resume``)."""
    overwrite: bool = False
    """Write into ``save_dir`` even if it exists and is not empty (otherwise refused before any work);
    the files an earlier run of this module wrote there (:data:`agents.training.resume.RUN_FILES`) are
    removed first, others kept."""
    resume: str | None = None
    """Continue the interrupted run in this folder to its total, from its latest checkpoint (the run's
    ``train_args.json`` gives every other setting, and one given with another value is refused; it needs
    ``checkpoint_freq > 0``)."""


def _is_count(value: Any, least: int) -> bool:
    return not isinstance(value, bool) and isinstance(value, int) and value >= least


def _non_finite(value: Any, where: str) -> tuple[str, float] | None:
    """``(place, number)`` of the first NaN or inf number in ``value`` (place: ``where[key]...``)."""
    if isinstance(value, dict):
        found = (_non_finite(v, f"{where}[{k!r}]") for k, v in value.items())
    elif isinstance(value, (list, tuple)):
        found = (_non_finite(v, f"{where}[{i}]") for i, v in enumerate(value))
    else:
        numeric = isinstance(value, (float, np.floating))
        return (where, value) if numeric and not math.isfinite(float(value)) else None
    return next((w for w in found if w is not None), None)


def check_args(args: TrainArgs) -> None:
    """``ValueError`` naming the first bad setting of ``args`` (and, unless resuming, a ``save_dir``
    that may not be written), before any work."""
    if args.algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {args.algo!r}")
    if args.env not in ENV_IDS:
        raise ValueError(f"env must be one of {sorted(ENV_IDS)}, got {args.env!r}")
    for name in ("total_timesteps", "n_envs", "history"):
        value = getattr(args, name)
        if value is not None and not _is_count(value, 1):
            raise ValueError(f"{name} must be None or an integer >= 1, got {value!r}")
    if not _is_count(args.seed, 0) or args.seed >= 2**32:
        raise ValueError("seed must be an integer in [0, 2**32 - 1] (SB3 seeds numpy's global generator "
                         f"with it, which takes 32-bit seeds), got {args.seed!r}")
    if args.threads < 1:
        raise ValueError(f"threads must be >= 1, got {args.threads!r}")
    if not _is_count(args.eval_seeds, 0):
        raise ValueError(f"eval_seeds must be an integer >= 0 (0: no held-out score), "
                         f"got {args.eval_seeds!r}")
    if args.eval_max_steps is not None and not _is_count(args.eval_max_steps, 1):
        raise ValueError(f"eval_max_steps must be None or an integer >= 1, got {args.eval_max_steps!r}")
    noise = args.eval_noise
    if (not isinstance(noise, (list, tuple)) or not noise
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
                       for x in noise)):
        raise ValueError(f"eval_noise must be a non-empty list of finite pixel noise levels >= 0, "
                         f"got {noise!r}")
    bad = _non_finite(args.overrides, "overrides")
    if bad is not None:
        raise ValueError(f"{bad[0]} must be a finite number (train_args.json stores it for --resume), "
                         f"got {bad[1]!r}")
    if args.hyperparams is not None:
        check_hyperparams_file(args.hyperparams)
    training_mix(args)
    from agents.benchmark.distribution import check_gap

    check_gap(args.gap)
    for name, low in (("val_freq", 0), ("val_episodes", 1), ("checkpoint_freq", 0), ("eval_freq", 0)):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if args.val_freq and args.env != "single":
        raise ValueError(f"val_freq (the validation set) works with env='single' only, got env={args.env!r}")
    if args.gap and args.env != "single":
        raise ValueError(f"gap (--gap) is drawn per scenario of the single-follower training distribution; "
                         f"env={args.env!r} trains on fixed groups: use env='single', got gap={args.gap!r}")
    if args.resume is None:
        check_output_dir("--save-dir", args.save_dir, overwrite=args.overwrite)


def check_hyperparams_file(path: str | Path) -> dict:
    """The table of a hyperparameter file: ``ValueError`` naming the file (and where, for bad YAML)
    if it is missing, unreadable, not YAML or not a mapping of env ids to entries."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"hyperparams file {str(path)!r} does not exist")
    try:
        table = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"hyperparams file {str(path)!r} cannot be read: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ValueError(f"hyperparams file {str(path)!r} is not valid YAML{where}: {problem}") from None
    if table is not None and not isinstance(table, dict):
        raise ValueError(f"hyperparams file {str(path)!r} must be a mapping of env ids to entries "
                         f"(as RL Zoo's), got a {type(table).__name__}")
    return table or {}


def training_mix(args: TrainArgs) -> tuple[list[Any], np.ndarray] | None:
    """The leaders' mix of ``args`` as :func:`agents.benchmark.distribution.check_mix` returns it, each spec
    resolved to a maneuver; None for the default (the random leader alone, today's draw)."""
    from agents.benchmark.distribution import RANDOM_LEADER, check_mix

    specs, _ = check_mix(list(args.maneuvers) if isinstance(args.maneuvers, tuple) else args.maneuvers,
                         list(args.maneuver_weights) if isinstance(args.maneuver_weights, tuple)
                         else args.maneuver_weights)
    if specs == [RANDOM_LEADER]:
        return None
    from agents.benchmark.harness import resolve_maneuver

    resolved = [m if isinstance(m, str) and m == RANDOM_LEADER else resolve_maneuver(m)[1] for m in specs]
    return check_mix(resolved, args.maneuver_weights)
