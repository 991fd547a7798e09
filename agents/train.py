"""Train a learned follower with Stable-Baselines3 (PPO, SAC, TD3): ``vfl train``, ``main(TrainArgs())``.

Single follower (``env="single"``): :class:`agents.scenario_env.ScenarioVecEnv`, groups of
:class:`vfl_env.FollowTheLeaderVectorEnv`, each group one scenario of the training distribution
(:func:`agents.distribution.sample_scenarios`: random leaders, slots over the annulus, ``dt``,
noise, dropout), re-drawn every ``redraw_every`` rollouts (hyperparameter block ``scenarios``).
N followers (``env="formation"``): one :class:`vfl_env.FormationVectorEnv` per training group (B copies
x N followers in one batch), with parameter sharing through :class:`agents.sb3_vec.FormationVectorAdapter`
(a slot per copy and follower).

Wrappers, bottom to top: adapter -> ``VecMonitor`` (raw episode returns) ->
:class:`agents.shaping.VecRewardShaping` (hyperparameters ``action_rate_weight`` and
``failure_penalty``; none in eval envs) -> :class:`agents.features.VecFeatures` (hyperparameter
``features``) -> :class:`agents.history.VecHistory` (the last ``history`` observations and actions)
-> ``VecNormalize`` (of that history vector; rewards too unless the hyperparameters say otherwise;
outermost, so that off-policy replay buffers store the raw vectors).  Hyperparameters come from
RL-Zoo-style files ``agents/hyperparams/{algo}.yml`` keyed by env id.

By default the training distribution uses only :class:`~vfl_env.sim.maneuvers.RandomManeuver`
leaders; ``maneuvers`` (with ``maneuver_weights``) sets a mix of leaders instead, ``random`` being
that random leader, drawn by weight per scenario (per training group with ``env="formation"``;
:func:`training_mix`).  The named maneuvers :data:`HELD_OUT` (``paper``, ``weave``, ``figure_eight``,
``stop_and_go``) and the held-out slots (:data:`agents.distribution.HELD_OUT_SLOTS`) are never seen
in training (:func:`agents.distribution.check_training` guards every training config).  The eval
callback scores the held-out maneuvers for monitoring only: the model saved is the last one, not the
best on the held-out set.  At the end, unless ``eval_seeds=0``, the summary gets the held-out score
(:mod:`agents.train_score`): the model and the tuned baseline ``observer-tuned`` on the held-out
maneuvers x slots, noise-free and at 1 px (``held_out.json`` in ``save_dir``).

Output in ``save_dir``: ``model.zip`` (it carries ``vfl_meta``: observation names, history length and
the settings an env must match), ``vecnormalize.pkl``, ``train_args.json``, ``checkpoints/`` and
``eval/evaluations.npz`` when enabled, ``logs/progress.csv`` (SB3's logger; a resumed run goes on in
``logs/progress_from_<N>.csv``), ``tb/`` with TensorBoard, ``held_out.json`` (the held-out score).
An existing non-empty ``save_dir`` is refused unless ``overwrite``, which, once every setting has been
checked and just before training, removes the files of an earlier run that this module writes
(:data:`RUN_FILES`; others, such as a user's notes, stay); nothing is created in ``save_dir`` before
that point, so a refused run leaves no folder behind.  The model, the normaliser and
``train_args.json`` are written atomically (:mod:`agents.paths`).  ``train_args.json`` is written
first (``summary: null`` until the end); ``resume=DIR`` continues such a run from its newest
checkpoint to its total with ``reset_num_timesteps=False``, and refuses any other setting that
differs from the stored one (:func:`check_resume`; only ``progress_bar`` and ``verbose`` may change).
Checkpoints are taken at rollout boundaries and hold, besides the model and the VecNormalize
statistics, the RNG states, the state of every env layer, the callbacks' counters and an off-policy
replay buffer (:mod:`agents.checkpoints`), so a resumed run ends with exactly the parameters of the
uninterrupted one (PPO, SAC and TD3, single and formation; not with gSDE).  The same ``seed`` gives
identical parameters (CPU, same ``threads``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.paths import atomic_path, check_output_dir, write_text
from agents.zoo import read_entry
from vfl_env.sim.maneuvers import RandomManeuver

__all__ = ["TrainArgs", "main", "TRAIN_GROUPS", "HELD_OUT", "ENV_IDS", "ALGOS", "load_hyperparams",
           "make_train_env", "make_eval_env", "obs_config", "RUN_FILES", "RESUME_MAY_CHANGE",
           "check_resume", "remove_previous_run"]

ALGOS = ("ppo", "sac", "td3")
#: hyperparameter-file keys of the two env kinds
ENV_IDS = {"single": "vfl_env/FollowTheLeader-v1", "formation": "vfl_env/formation_v1"}
#: the named maneuvers kept out of training (evaluation only)
HELD_OUT = ("paper", "weave", "figure_eight", "stop_and_go")

#: The formation path's training groups: (leader maneuver, desired slot, pixel noise std) per group
#: (the single follower draws from :func:`agents.distribution.sample_scenarios` instead).  Envs are
#: dealt to the groups in turn (env j joins group j mod 8), so ``n_envs >= 8`` uses all of them.
#: Speeds 0.2-1.6 m/s, turn rates up to 0.8 rad/s, slots on both sides and behind, noise 0-2 px.
TRAIN_GROUPS: tuple[tuple[RandomManeuver, tuple[float, float], float], ...] = (
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), (1.5, 1.0), 0.0),
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), (1.5, 1.0), 1.0),
    (RandomManeuver(speed_range=(0.2, 0.9), max_turn_rate=0.4), (1.5, 1.0), 0.5),
    (RandomManeuver(speed_range=(0.9, 1.6), max_turn_rate=0.4), (1.5, 1.0), 2.0),
    (RandomManeuver(speed_range=(0.5, 1.2), max_turn_rate=0.8, max_frequency=0.25), (1.5, 1.0), 1.0),
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), (1.5, -1.0), 0.0),
    (RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5), (2.0, 0.0), 1.0),
    (RandomManeuver(speed_range=(0.4, 1.2), max_turn_rate=0.6, max_frequency=0.3), (1.2, 1.2), 0.5),
)

#: hyperparameter-file keys that are not keyword arguments of the algorithm
_ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "history", "scenarios", "features",
             "action_rate_weight", "failure_penalty",
             "precision_weight", "precision_scale", "freeze_normalizer_at")  # agents.precision.KEYS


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
    ``env="formation"``): ``random`` (the random leader of :mod:`agents.distribution`), built-in names
    other than the held-out ones (``straight``, ``circle``), ``module:function`` (anything
    :func:`agents.evaluate.resolve_maneuver` takes); give strings, so that ``--resume`` can rebuild them."""
    maneuver_weights: tuple[float, ...] | None = None
    """One positive weight per maneuver (None: equal); a scenario's leader is drawn by weight."""
    save_dir: str = "runs/train"
    """Where the model, normalisation statistics, checkpoints and logs go."""
    checkpoint_freq: int = 0
    """Save a checkpoint at the first rollout boundary at or past every multiple of this many env steps,
    and at the end (0: none); :mod:`agents.checkpoints` says what one holds."""
    eval_freq: int = 0
    """Score the held-out maneuvers every this many env steps (0: never); logged, not used to pick."""
    eval_episodes: int = 4
    """Episodes per evaluation (spread over the held-out maneuvers)."""
    val_freq: int = 0
    """Score the training-side validation set (:mod:`agents.validation`) every this many env steps and
    keep the best model in ``save_dir/best`` (0: never); single follower only."""
    val_episodes: int = 16
    """Validation scenarios (each scored noise-free and at 1 px)."""
    eval_seeds: int = 5
    """Seeds of the held-out score at the end (:mod:`agents.train_score`: the model and the tuned
    baseline on the held-out maneuvers x slots); 0: no score."""
    eval_noise: tuple[float, ...] = (0.0, 1.0)
    """Pixel noise levels (px) of that score."""
    eval_max_steps: int | None = None
    """Episode length of that score; None: the env's (30 s)."""
    tensorboard: bool = False
    """Write TensorBoard logs to ``save_dir/tb``."""
    progress_bar: bool = True
    """Show a progress bar (tqdm + rich)."""
    threads: int = 1
    """torch CPU threads (the env runs in the same process)."""
    verbose: int = 0
    """SB3 verbosity (0 silent, 1 info)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Algorithm keyword arguments that replace the file's (e.g. ``{"learning_rate": 1e-3}``)."""
    overwrite: bool = False
    """Write into ``save_dir`` even if it exists and is not empty (otherwise refused before any work);
    the files an earlier run of this module wrote there (:data:`RUN_FILES`) are removed first, others kept."""
    resume: str | None = None
    """Continue the interrupted run in this folder to its total, from its latest checkpoint (the run's
    ``train_args.json`` gives every other setting, and one given with another value is refused; it needs
    ``checkpoint_freq > 0``)."""


#: What a run writes in its ``save_dir``, as ``(folder, file name pattern)`` (``""``: the folder
#: itself): the files ``overwrite`` removes (with the atomic writes' temporary files) before training.
RUN_FILES: tuple[tuple[str, str], ...] = (
    ("", r"model\.zip|vecnormalize\.pkl|train_args\.json|held_out\.json|validation(_episodes)?\.csv"),
    ("best", r"model\.zip|vecnormalize\.pkl|best\.json"),
    ("checkpoints", r"model_(state_|replay_buffer_|vecnormalize_)?\d+_steps\.(zip|pkl)"),
    ("eval", r"evaluations\.npz"),
    ("logs", r"progress(_from_\d+)?\.csv"),
    ("tb", r"events\.out\.tfevents\..*"),
)

#: the settings a resumed run may take from its own command line (they change what is shown while it
#: runs, not what it writes); every other one comes from the run's train_args.json
RESUME_MAY_CHANGE = ("progress_bar", "verbose")
#: how the refusals name a setting (its ``vfl train`` flag)
_FLAGS = {"overrides": "--set", "progress_bar": "--no-progress-bar"}


# ----------------------------------------------------------------------------- hyperparameters
def default_hyperparams_path(algo: str) -> Path:
    return Path(__file__).parent / "hyperparams" / f"{algo}.yml"


def load_hyperparams(algo: str, env: str = "single", path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameters for ``algo`` on ``env`` from an RL Zoo hyperparameter file, as the flat keys
    this module builds from (:func:`agents.zoo.read_entry`; the file's ``vfl_train`` block adds ours)."""
    import yaml

    path = Path(path) if path is not None else default_hyperparams_path(algo)
    if not path.is_file():
        raise ValueError(f"hyperparams file {str(path)!r} does not exist")
    table = yaml.safe_load(path.read_text()) or {}
    key = ENV_IDS[env]
    if key not in table:
        raise ValueError(f"hyperparams file {str(path)!r} has no entry {key!r}; it has {sorted(table)}")
    return read_entry(table[key], (table.get("vfl_train") or {}).get(key))


def _schedule(value: Any) -> Any:
    """RL-Zoo's ``lin_<x>``: a linear decay from x to 0 over training."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def _algo_kwargs(hp: dict[str, Any], algo: str) -> dict[str, Any]:
    import torch.nn as nn

    kwargs = {k: _schedule(v) for k, v in hp.items() if k not in _ZOO_KEYS}
    policy_kwargs = dict(kwargs.pop("policy_kwargs", None) or {})
    activations = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
    if isinstance(policy_kwargs.get("activation_fn"), str):
        name = policy_kwargs["activation_fn"].lower()
        if name not in activations:
            raise ValueError(
                f"policy_kwargs.activation_fn must be one of {sorted(activations)}, got {name!r}")
        policy_kwargs["activation_fn"] = activations[name]
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if algo in ("sac", "td3") and isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if algo == "td3" and "action_noise_std" in kwargs:
        kwargs["_action_noise_std"] = kwargs.pop("action_noise_std")
    return kwargs


# ----------------------------------------------------------------------------------- the envs
def obs_config(args: TrainArgs) -> dict[str, Any]:
    """The config keywords that fix the observation space (shared by every training group)."""
    return {"sensing": args.sensing, "leader_velocity": args.leader_velocity}


def _deal(n_envs: int, n_groups: int) -> list[int]:
    return [n_envs // n_groups + (g < n_envs % n_groups) for g in range(n_groups)]


def scenario_layout(hp: dict[str, Any], n_envs: int) -> tuple[int, int, int]:
    """``(groups, envs_per_group, redraw_every)`` of the single-follower training env: ``n_envs`` envs
    in groups of the hyperparameter block ``scenarios.envs_per_group`` (fewer if ``n_envs`` is smaller)."""
    block = dict(hp.get("scenarios") or {})
    unknown = set(block) - {"envs_per_group", "redraw_every"}
    if unknown:
        raise ValueError(f"hyperparameter block 'scenarios' takes envs_per_group and redraw_every, "
                         f"got {sorted(unknown)}")
    per = min(int(block.get("envs_per_group", 1)), n_envs)
    if per < 1 or n_envs % per:
        raise ValueError(f"n_envs ({n_envs}) must be a multiple of scenarios.envs_per_group ({per})")
    return n_envs // per, per, int(block.get("redraw_every", 0))


def make_train_env(args: TrainArgs, n_envs: int, hp: dict[str, Any] | None = None):
    """The raw SB3 VecEnv of the training distribution (no Monitor/Normalize/History yet)."""
    from agents.scenario_env import ScenarioVecEnv

    mix = training_mix(args)
    maneuvers, weights = (None, None) if mix is None else mix
    if args.env == "single":
        groups, per, _ = scenario_layout(hp or {}, n_envs)
        return ScenarioVecEnv(groups, per, seed=args.seed, obs_config=obs_config(args), maneuvers=maneuvers,
                              weights=weights)
    counts = _deal(n_envs, len(TRAIN_GROUPS))
    leaders = [m for m, _slot, _noise in TRAIN_GROUPS]
    if mix is not None:  # group g's leader drawn from the mix; "random" keeps the group's own
        from agents.distribution import RANDOM_LEADER

        rng = np.random.default_rng([int(args.seed), 0x7D15, 2])
        picks = [maneuvers[int(rng.choice(len(maneuvers), p=weights))] for _ in TRAIN_GROUPS]
        leaders = [own if isinstance(p, str) and p == RANDOM_LEADER else p for own, p in zip(leaders, picks)]
    return _formation_env(args, [(k, {"maneuver": m, "noise_std": noise})
                                 for m, (_, _slot, noise), k in zip(leaders, TRAIN_GROUPS, counts) if k > 0])


def _formation_env(args: TrainArgs, groups: list[tuple[int, dict[str, Any]]]):
    """``env="formation"``: one FormationVectorEnv of ``k`` copies per ``(k, config)`` group, as SB3 slots."""
    from gymnasium.vector import AutoresetMode

    from agents.sb3_vec import FormationVectorAdapter
    from vfl_env import FormationVectorEnv

    return FormationVectorAdapter([
        FormationVectorEnv(num_envs=k, n_followers=args.n_followers, formation=args.formation,
                           autoreset_mode=AutoresetMode.SAME_STEP, **config, **obs_config(args))
        for k, config in groups
    ])


def make_eval_env(args: TrainArgs, maneuvers: tuple[str, ...] = HELD_OUT):
    """The held-out maneuvers, noise-free, at the default slot (one sub-env each), raw SB3 VecEnv."""
    from gymnasium.vector import AutoresetMode

    from agents.sb3_vec import VectorEnvAdapter
    from vfl_env import FollowTheLeaderVectorEnv

    if args.env == "single":
        return VectorEnvAdapter([
            FollowTheLeaderVectorEnv(num_envs=1, autoreset_mode=AutoresetMode.SAME_STEP, maneuver=m,
                                     **obs_config(args))
            for m in maneuvers
        ])
    return _formation_env(args, [(1, {"maneuver": m}) for m in maneuvers])


def _observation_names(args: TrainArgs) -> tuple[str, ...]:
    from vfl_env.sim.config import make_config
    from vfl_env.sim.world import observation_names

    return observation_names(make_config(**obs_config(args)))


def _wrap(venv, hp: dict[str, Any], history: int, gamma: float, training: bool = True,
          names: tuple[str, ...] | None = None):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.features import VecFeatures
    from agents.history import VecHistory
    from agents.shaping import VecRewardShaping

    norm = hp.get("normalize", True)
    norm = {} if norm is True else (dict(norm) if isinstance(norm, dict) else None)
    venv = VecMonitor(venv)
    weight, fail = float(hp.get("action_rate_weight", 0.0)), float(hp.get("failure_penalty", 0.0))
    if weight > 0 or fail > 0:  # eval envs: no shaping, same chain (SB3 syncs VecNormalize along it)
        venv = VecRewardShaping(venv, weight, fail) if training else VecRewardShaping(venv)
    if training and float(hp.get("precision_weight", 0.0)) > 0:  # agents.precision
        from agents.precision import VecPrecisionReward

        venv = VecPrecisionReward(venv, float(hp["precision_weight"]), float(hp.get("precision_scale", 0.05)))
    if hp.get("features") is not None:
        venv = VecFeatures(venv, names, hp["features"])
    venv = VecHistory(venv, length=history)
    if norm is None:
        return venv
    if training:
        return VecNormalize(venv, gamma=gamma, **{"norm_obs": True, "norm_reward": True, **norm})
    return VecNormalize(venv, training=False, norm_obs=norm.get("norm_obs", True), norm_reward=False)


# ------------------------------------------------------------------------------------- main
def _check(args: TrainArgs) -> None:
    if args.algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {args.algo!r}")
    if args.env not in ENV_IDS:
        raise ValueError(f"env must be one of {sorted(ENV_IDS)}, got {args.env!r}")
    for name in ("total_timesteps", "n_envs", "history"):
        value = getattr(args, name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{name} must be None or an integer >= 1, got {value!r}")
    if args.threads < 1:
        raise ValueError(f"threads must be >= 1, got {args.threads!r}")
    if isinstance(args.eval_seeds, bool) or not isinstance(args.eval_seeds, int) or args.eval_seeds < 0:
        raise ValueError(f"eval_seeds must be an integer >= 0 (0: no held-out score), "
                         f"got {args.eval_seeds!r}")
    if args.eval_max_steps is not None and (isinstance(args.eval_max_steps, bool) or not isinstance(
            args.eval_max_steps, int) or args.eval_max_steps < 1):
        raise ValueError(f"eval_max_steps must be None or an integer >= 1, got {args.eval_max_steps!r}")
    noise = args.eval_noise
    if (not isinstance(noise, (list, tuple)) or not noise
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
                       for x in noise)):
        raise ValueError(f"eval_noise must be a non-empty list of finite pixel noise levels >= 0, "
                         f"got {noise!r}")
    for name, low in (("val_freq", 0), ("val_episodes", 1)):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if args.val_freq and args.env != "single":
        raise ValueError(f"val_freq (the validation set) works with env='single' only, got env={args.env!r}")
    training_mix(args)
    if args.resume is None:
        check_output_dir("--save-dir", args.save_dir, overwrite=args.overwrite)


def training_mix(args: TrainArgs) -> tuple[list[Any], np.ndarray] | None:
    """The leaders' mix of ``args`` as :func:`agents.distribution.check_mix` returns it, each spec
    resolved to a maneuver; None for the default (the random leader alone, today's draw)."""
    from agents.distribution import RANDOM_LEADER, check_mix

    specs, _ = check_mix(list(args.maneuvers) if isinstance(args.maneuvers, tuple) else args.maneuvers,
                         list(args.maneuver_weights) if isinstance(args.maneuver_weights, tuple)
                         else args.maneuver_weights)
    if specs == [RANDOM_LEADER]:
        return None
    from agents.evaluate import resolve_maneuver

    resolved = [m if isinstance(m, str) and m == RANDOM_LEADER else resolve_maneuver(m)[1] for m in specs]
    return check_mix(resolved, args.maneuver_weights)


def remove_previous_run(save: Path) -> list[Path]:
    """Remove the files of :data:`RUN_FILES` in ``save`` (and the folders of them left empty); returns
    what was removed.  Anything else in ``save`` stays."""
    import re

    removed = []
    for sub, pattern in RUN_FILES:
        folder = save / sub if sub else save
        if not folder.is_dir():
            continue
        temp = rf"\.(?:{pattern})\.\w+\.\w+"  # agents.paths.atomic_path's .NAME.XXXXXXXX.SUFFIX
        for path in sorted(folder.iterdir()):
            if (re.fullmatch(pattern, path.name) or re.fullmatch(temp, path.name)) and not path.is_dir():
                path.unlink()
                removed.append(path)
        if sub and not any(folder.iterdir()):
            folder.rmdir()
            removed.append(folder)
    return removed


def _flag(name: str) -> str:
    return _FLAGS.get(name, "--" + name.replace("_", "-"))


def _shown(value: Any) -> str:
    if value is None:
        return "default (unset)"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, (list, tuple)):
        return " ".join(str(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value)
    return str(value)


def check_resume(resume: str | Path, given: dict[str, Any]) -> dict[str, Any]:
    """The stored settings (``TrainArgs`` fields) of the run in folder ``resume``; ``ValueError`` if it
    has no train_args.json, or naming every setting of ``given`` (field: value, as set on the command
    line or in code) other than :data:`RESUME_MAY_CHANGE` that differs from the stored one."""
    run = Path(resume)
    path = run / "train_args.json"
    if not path.is_file():
        raise ValueError(f"--resume {str(run)!r}: no train_args.json there (not a vfl train run folder)")
    fields = {f.name for f in dataclasses.fields(TrainArgs)}
    stored = {k: v for k, v in json.loads(path.read_text())["args"].items() if k in fields}
    differ = []
    for name, value in given.items():
        if name in RESUME_MAY_CHANGE or name == "resume" or name not in fields:
            continue
        if name == "save_dir":
            if Path(value).resolve() != run.resolve():
                differ.append(f"--save-dir {value} differs from --resume {run} (a resumed run writes "
                              f"into its own folder)")
        elif name == "overwrite":
            if value:
                differ.append("--overwrite would remove the run being resumed")
        elif json.dumps(_jsonable(value)) != json.dumps(_jsonable(stored.get(name))):
            shown = "" if isinstance(value, bool) else f" {_shown(value)}"
            differ.append(f"{_flag(name)}{shown} differs from its {_shown(stored.get(name))}")
    if differ:
        raise ValueError(f"--resume takes every setting from {str(path)!r}; {'; '.join(differ)} "
                         f"(drop the flag{'s' if len(differ) > 1 else ''})")
    return stored


def _resumed(args: TrainArgs) -> tuple[TrainArgs, Path, Path | None]:
    """The stored settings of the run in ``args.resume`` and its latest checkpoint ``(model zip,
    vecnormalize pkl or None)``; ``ValueError`` saying what is missing, or naming a setting of
    ``args`` other than its default that differs from the stored one.  A checkpoint's zip is
    written last (:mod:`agents.checkpoints`), so the newest one is complete."""
    import re

    run = Path(args.resume)
    default = TrainArgs()
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainArgs)
             if _jsonable(getattr(args, f.name)) != _jsonable(getattr(default, f.name))}
    values = check_resume(run, given)
    values.update(save_dir=str(run), resume=str(run), progress_bar=args.progress_bar, verbose=args.verbose)
    resumed = TrainArgs(**values)
    steps = sorted((int(m.group(1)), p) for p in (run / "checkpoints").glob("model_*_steps.zip")
                   if (m := re.fullmatch(r"model_(\d+)_steps\.zip", p.name)))
    if not steps:
        raise ValueError(f"--resume {str(run)!r}: no checkpoint in {str(run / 'checkpoints')!r} (train "
                         "with --checkpoint-freq N > 0 to be able to resume)")
    from agents.checkpoints import checkpoint_files

    n, model = steps[-1]
    norm = checkpoint_files(run / "checkpoints", n)["vecnormalize"]
    return resumed, model, norm if norm.is_file() else None


def _checkpoint_callback(every: int, folder: Path, extra=None):
    """The checkpoint callback of a run (:class:`agents.checkpoints.RolloutCheckpoint`)."""
    from agents.checkpoints import RolloutCheckpoint

    return RolloutCheckpoint(every, folder, extra)


def _restore_evaluations(callback, path: Path, done: int, n_slots: int) -> None:
    """An EvalCallback of a resumed run goes on from the checkpoint: its call counter and the
    evaluations it had logged up to ``done`` steps (``path``: its evaluations.npz)."""
    callback.n_calls = done // n_slots
    if not path.is_file():
        return
    with np.load(path) as logged:
        keep = logged["timesteps"] <= done
        callback.evaluations_timesteps = [int(t) for t in logged["timesteps"][keep]]
        callback.evaluations_results = [list(r) for r in logged["results"][keep]]
        callback.evaluations_length = [list(r) for r in logged["ep_lengths"][keep]]


def _validation_callback(args: TrainArgs, save: Path, total: int, n_envs: int):
    """The validation callback of a run (:class:`agents.validation.ValidationCallback`): the run's mix,
    a validation seed that no training draw of this run uses."""
    from agents.validation import VALIDATION_SEED, ValidationCallback, check_disjoint, validation_scenarios

    check_disjoint(VALIDATION_SEED, args.seed, total // n_envs + 1)  # a draw takes >= 1 step per env
    mix = training_mix(args)
    scenarios = validation_scenarios(args.val_episodes, VALIDATION_SEED, *(mix or (None, None)))
    return ValidationCallback(args.val_freq, save, scenarios, obs_config(args))


def _logger(save: Path, tensorboard: bool, verbose: int, suffix: str = ""):
    """SB3's logger writing into the run folder: ``logs/progress{suffix}.csv`` (a resumed run's
    ``_from_<N>``: SB3 truncates the file it opens), ``tb/`` with TensorBoard, stdout with ``verbose``.
    (SB3's default with ``tensorboard_log=None`` makes an empty folder ``SB3-<timestamp>`` in the
    system temp dir every run.)"""
    from stable_baselines3.common.logger import Logger, make_output_format

    (save / "logs").mkdir(parents=True, exist_ok=True)
    formats = [make_output_format("csv", str(save / "logs"), log_suffix=suffix)]
    if tensorboard:
        formats.append(make_output_format("tensorboard", str(save / "tb")))
    if verbose:
        formats.append(make_output_format("stdout", str(save / "logs")))
    return Logger(folder=str(save / "logs"), output_formats=formats)


def main(args: TrainArgs) -> dict[str, Any]:
    """Train, save to ``args.save_dir``; returns a summary (paths, steps, wall time).  With
    ``args.resume``, continue that run from its latest checkpoint to its total."""
    _check(args)
    checkpoint = norm_checkpoint = None
    if args.resume is not None:
        args, checkpoint, norm_checkpoint = _resumed(args)
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(args.threads)
    hp = load_hyperparams(args.algo, args.env, args.hyperparams)
    from agents.precision import KEYS as PRECISION_KEYS

    hp.update({k: v for k, v in args.overrides.items() if k in PRECISION_KEYS})  # --set may give them
    n_envs = int(args.n_envs or hp.get("n_envs", 8))
    history = int(args.history or hp.get("history", 4))
    total = int(args.total_timesteps or float(hp.get("n_timesteps", 100_000)))
    kwargs = _algo_kwargs({**hp, **args.overrides}, args.algo)
    noise_std = kwargs.pop("_action_noise_std", None)
    if noise_std is not None:
        kwargs["action_noise"] = NormalActionNoise(np.zeros(2), noise_std * np.ones(2))
    gamma = float(kwargs.get("gamma", 0.99))
    save = Path(args.save_dir)  # created only once every setting has been accepted

    names = _observation_names(args)
    raw = make_train_env(args, n_envs, hp)
    venv = _wrap(raw, hp, history, gamma, names=names)
    n_slots = venv.num_envs
    algo_cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[args.algo]
    state = None
    if checkpoint is None:
        import warnings

        with warnings.catch_warnings(record=True) as caught:  # shown only if the settings are accepted
            warnings.simplefilter("always")
            try:
                model = algo_cls(hp.get("policy", "MlpPolicy"), venv, seed=args.seed, device="cpu",
                                 verbose=args.verbose, **kwargs)
            except (AssertionError, TypeError, ValueError) as exc:  # SB3 checks its settings with asserts
                venv.close()
                raise ValueError(f"{args.algo.upper()} refused its settings (the hyperparameter file and "
                                 f"--set {args.overrides or {}}): {exc}") from exc
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    else:
        from agents.checkpoints import load_state

        if norm_checkpoint is not None:
            from stable_baselines3.common.vec_env import VecNormalize

            venv = VecNormalize.load(str(norm_checkpoint), venv.venv)
        state = load_state(checkpoint)  # None: an older checkpoint, its envs restart their episodes
        model = algo_cls.load(checkpoint, env=venv, device="cpu", force_reset=state is None)
    if checkpoint is None:  # the settings before any step, so that an interrupted run can be resumed
        if args.overwrite:
            remove_previous_run(save)
        save.mkdir(parents=True, exist_ok=True)
        write_text(save / "train_args.json", json.dumps(
            {"args": _jsonable(dataclasses.asdict(args)), "summary": None}, indent=2) + "\n")
    suffix = f"_from_{int(model.num_timesteps)}" if checkpoint is not None else ""
    model.set_logger(_logger(save, args.tensorboard, args.verbose, suffix))
    model.vfl_meta = {
        "format": 1,
        "algo": args.algo,
        "env": args.env,
        "observation_names": list(names),
        "history": history,
        "features": hp.get("features"),
        "action_rate_weight": float(hp.get("action_rate_weight", 0.0)),
        "failure_penalty": float(hp.get("failure_penalty", 0.0)),
        "precision_weight": float(hp.get("precision_weight", 0.0)),
        "precision_scale": float(hp.get("precision_scale", 0.05)),
        "scenarios": dict(hp.get("scenarios") or {}) if args.env == "single" else None,
        "sensing": args.sensing,
        "leader_velocity": args.leader_velocity,
        "normalize": "vecnormalize.pkl" if hp.get("normalize", True) else None,
    }

    callbacks = []
    redraw = None
    redraw_every = scenario_layout(hp, n_envs)[2] if args.env == "single" else 0
    if redraw_every:
        from agents.scenario_env import RedrawCallback

        redraw = RedrawCallback(raw, redraw_every)
        callbacks.append(redraw)
    eval_env = evaluation = None
    if args.eval_freq:
        eval_env = _wrap(make_eval_env(args), hp, history, gamma, training=False, names=names)
        eval_env.seed(args.seed + 100_000)
        evaluation = EvalCallback(eval_env, n_eval_episodes=args.eval_episodes,
                                  eval_freq=max(args.eval_freq // n_slots, 1), log_path=str(save / "eval"),
                                  deterministic=True, verbose=args.verbose)
    if args.checkpoint_freq:
        from agents.checkpoints import env_state

        def extra() -> dict[str, Any]:  # what a resumed run needs besides the model and its env
            return {"redraw_rollouts": redraw.rollouts if redraw is not None else None,
                    "eval_env": env_state(eval_env) if eval_env is not None else None}

        callbacks.append(_checkpoint_callback(args.checkpoint_freq, save / "checkpoints", extra))
    if evaluation is not None:
        callbacks.append(evaluation)
    if hp.get("freeze_normalizer_at"):
        from agents.precision import FreezeNormalizer

        callbacks.append(FreezeNormalizer(int(hp["freeze_normalizer_at"])))
    validation = _validation_callback(args, save, total, n_envs) if args.val_freq else None
    if validation is not None:
        callbacks.append(validation)
    done = int(model.num_timesteps) if checkpoint is not None else 0
    if state is not None:  # last before learn: nothing may draw from the restored generators
        from agents.checkpoints import restore, set_env_state

        if redraw is not None:
            redraw.rollouts = state["redraw_rollouts"]
        if validation is not None:
            validation.restore(done)
        if evaluation is not None:
            _restore_evaluations(evaluation, save / "eval" / "evaluations.npz", done, n_slots)
            if state.get("eval_env") is not None:
                set_env_state(eval_env, state["eval_env"])
        restore(model, state, checkpoint)

    start = time.perf_counter()
    try:
        model.learn(total_timesteps=max(total - done, 0), callback=callbacks or None,
                    progress_bar=args.progress_bar, reset_num_timesteps=checkpoint is None)
    finally:  # logs/progress.csv complete and closed, also when the run is interrupted
        model.logger.close()
    wall = time.perf_counter() - start

    with atomic_path(save / "model.zip") as tmp:
        model.save(tmp)
    normalize = venv if hasattr(venv, "obs_rms") else None
    if normalize is not None:
        with atomic_path(save / "vecnormalize.pkl") as tmp:
            normalize.save(str(tmp))
    summary = {
        "model": str(save / "model.zip"),
        "vecnormalize": str(save / "vecnormalize.pkl") if normalize is not None else None,
        "algo": args.algo,
        "env": args.env,
        "seed": args.seed,
        "total_timesteps": int(model.num_timesteps),
        "n_envs": n_envs,
        "history": history,
        "wall_time_s": round(wall, 1),
        "torch_threads": args.threads,
        "resumed_from": str(checkpoint) if checkpoint is not None else None,
    }
    venv.close()
    if eval_env is not None:
        eval_env.close()
    if args.eval_seeds:
        from agents.train_score import held_out_score

        summary["held_out"] = held_out_score(
            save, seeds=args.eval_seeds, noise_levels=tuple(args.eval_noise),
            n_followers=args.n_followers if args.env == "formation" else 1, formation=args.formation,
            max_steps=args.eval_max_steps, progress=args.progress_bar)
    write_text(save / "train_args.json", json.dumps(
        {"args": _jsonable(dataclasses.asdict(args)), "summary": summary}, indent=2) + "\n")
    return summary


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)
