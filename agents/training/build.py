"""What one ``vfl train`` run is made of: its envs, its model and its callbacks, built from
:class:`~agents.training.args.TrainArgs` and the hyperparameter file.

- :func:`setup`: the hyperparameters (:func:`agents.training.zoo.load_hyperparams` with the
  ``overrides``), the run's sizes and the training VecEnv, wrapped (:func:`wrap`), with a checkpoint's
  VecNormalize statistics when resuming;
- :func:`new_model` / :func:`load_model`: the SB3 algorithm, fresh or from a checkpoint;
- :func:`attach_logger`: SB3's logger into the run folder and the model's ``vfl_meta``;
- :func:`make_callbacks`: the scenario re-draw, the checkpoints (:func:`checkpoint_callback`) and the
  held-out evaluation.

The envs: :func:`make_train_env` (the training distribution: scenario groups for one follower,
:func:`formation_scenarios` for formations) and :func:`make_eval_env` (the
held-out maneuvers), both raw SB3 VecEnvs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.training.args import HELD_OUT, TrainArgs, training_mix
from agents.training.zoo import load_hyperparams

__all__ = ["Setup", "Callbacks", "setup", "new_model", "load_model", "attach_logger", "make_callbacks",
           "checkpoint_callback", "algo_kwargs", "obs_config", "scenario_layout", "formation_scenarios",
           "formation_configs",
           "make_train_env",
           "make_eval_env", "observation_names", "wrap"]

#: hyperparameter-file keys that are not keyword arguments of the algorithm
_ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "history", "scenarios", "features",
             "action_rate_weight", "failure_penalty",
             "precision_weight", "precision_scale", "freeze_normalizer_at")  # agents.training.precision.KEYS


# ----------------------------------------------------------------------------- hyperparameters
def _schedule(value: Any) -> Any:
    """RL-Zoo's ``lin_<x>``: a linear decay from x to 0 over training."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def algo_kwargs(hp: dict[str, Any], algo: str) -> dict[str, Any]:
    """The algorithm's keyword arguments from the flat hyperparameters (TD3's exploration noise as
    ``action_noise``)."""
    import torch.nn as nn
    from stable_baselines3.common.noise import NormalActionNoise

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
        noise_std = kwargs.pop("action_noise_std")
        kwargs["action_noise"] = NormalActionNoise(np.zeros(2), noise_std * np.ones(2))
    return kwargs


# ----------------------------------------------------------------------------------- the envs
def obs_config(args: TrainArgs) -> dict[str, Any]:
    """The config keywords that fix the observation space (shared by every training group)."""
    return {"sensing": args.sensing, "leader_velocity": args.leader_velocity}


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
    from agents.training.scenario_env import ScenarioVecEnv

    mix = training_mix(args)
    maneuvers, weights = (None, None) if mix is None else mix
    if args.env == "single":
        groups, per, _ = scenario_layout(hp or {}, n_envs)
        return ScenarioVecEnv(groups, per, seed=args.seed, obs_config=obs_config(args), maneuvers=maneuvers,
                              weights=weights, gap=args.gap)
    return _formation_env(args, formation_scenarios(args, n_envs, hp or {}, mix))


def formation_scenarios(args: TrainArgs, n_envs: int, hp: dict[str, Any],
                        mix: Any = None) -> list[tuple[int, dict[str, Any]]]:
    """``env="formation"``: ``(copies, config)`` groups of the training distribution, as the single
    follower's (:func:`~agents.benchmark.distribution.sample_scenarios`,
    draw 0 of the run's seed: ``seed * 1_000_000``, the leader mix and ``gap`` included), each link of a
    group's copies at the group's slot; drawn once for the run (``redraw_every`` must be 0) and each
    config checked by :func:`~agents.benchmark.distribution.check_training`; ``mix``: the leaders'
    mix as :func:`~agents.training.args.training_mix` gives it (None: the random leader).  The
    hyperparameters' ``scenarios`` block sets the copies per scenario (without it: one).  Before 0.3.0 a
    file without the block trained on :data:`~agents.benchmark.distribution.TRAIN_GROUPS`, every link at
    the formation's default slot, which is the paper's and held out."""
    from agents.training.scenario_env import draw_seed

    groups, per, redraw = scenario_layout(hp, n_envs)
    if redraw:
        raise ValueError(f"scenarios.redraw_every must be 0 with env='formation' (its scenarios are drawn "
                         f"once per run), got {redraw}")
    maneuvers, weights = (None, None) if mix is None else mix
    configs = formation_configs(groups, draw_seed(args.seed, 0), n_followers=args.n_followers,
                                formation=args.formation, maneuvers=maneuvers, weights=weights, gap=args.gap)
    return [(per, config) for config in configs]


def formation_configs(count: int, seed: int, *, n_followers: int, formation: Any, maneuvers: Any = None,
                      weights: Any = None, gap: Any = None) -> list[dict[str, Any]]:
    """The env keywords of ``count`` formation training scenarios: draws of
    :func:`~agents.benchmark.distribution.sample_scenarios` with ``seed``, each scenario's slot spread
    over the formation as the benchmark spreads it (:func:`agents.benchmark.harness.scenario_slots`: every
    link at the slot in a chain, a V scaled to it in a wedge), each checked whole by
    :func:`~agents.benchmark.distribution.check_training`.  A draw whose spread touches a held-out slot
    (a wedge's mirrored arm can) is skipped, so a chain takes the first ``count`` draws and another
    formation the first ``count`` that pass.  Used by ``vfl train --env formation`` and the RLlib backend."""
    from agents.benchmark.distribution import check_training, sample_scenarios
    from agents.benchmark.harness import scenario_slots

    group = {"n_followers": int(n_followers), "formation": formation}
    out: list[dict[str, Any]] = []
    draws = sample_scenarios(4 * count + 16, seed=seed, maneuvers=maneuvers, weights=weights, gap=gap)
    for scenario in draws:  # a prefix of more draws is the same draws: sample_scenarios is prefix-stable
        config = scenario.config()
        config["desired"] = scenario_slots({**group, **config}, config["desired"])
        try:
            check_training(config)
        except ValueError:
            if config["desired"] == scenario.desired:  # one slot, and the draw itself refused: a bug
                raise
            continue
        out.append(config)
        if len(out) == count:
            return out
    raise ValueError(f"only {len(out)} of {len(draws)} draws spread over formation={formation!r} with "
                     f"n_followers={n_followers} keep clear of the held-out slots; {count} are needed")


def _formation_env(args: TrainArgs, groups: list[tuple[int, dict[str, Any]]]):
    """``env="formation"``: one FormationVectorEnv of ``k`` copies per ``(k, config)`` group, as SB3 slots."""
    from gymnasium.vector import AutoresetMode

    from agents.training.vec import FormationVectorAdapter
    from vfl_env import FormationVectorEnv

    return FormationVectorAdapter([
        FormationVectorEnv(num_envs=k, n_followers=args.n_followers, formation=args.formation,
                           autoreset_mode=AutoresetMode.SAME_STEP, **config, **obs_config(args))
        for k, config in groups
    ])


def make_eval_env(args: TrainArgs, maneuvers: tuple[str, ...] = HELD_OUT):
    """The held-out maneuvers, noise-free, at the default slot (one sub-env each), raw SB3 VecEnv."""
    from gymnasium.vector import AutoresetMode

    from agents.training.vec import VectorEnvAdapter
    from vfl_env import FollowTheLeaderVectorEnv

    if args.env == "single":
        return VectorEnvAdapter([
            FollowTheLeaderVectorEnv(num_envs=1, autoreset_mode=AutoresetMode.SAME_STEP, maneuver=m,
                                     **obs_config(args))
            for m in maneuvers
        ])
    return _formation_env(args, [(1, {"maneuver": m}) for m in maneuvers])


def observation_names(args: TrainArgs) -> tuple[str, ...]:
    """The names of the observation entries of the envs ``args`` builds."""
    from vfl_env.sim.config import make_config
    from vfl_env.sim.world import observation_names as names

    return names(make_config(**obs_config(args)))


def wrap(venv, hp: dict[str, Any], history: int, gamma: float, training: bool = True,
         names: tuple[str, ...] | None = None):
    """``venv`` inside the run's wrappers, bottom to top: ``VecMonitor``, reward shaping (training
    envs only), features, history, ``VecNormalize`` (see :mod:`agents.training.train`)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.policies.features import VecFeatures
    from agents.policies.history import VecHistory
    from agents.training.shaping import VecRewardShaping

    norm = hp.get("normalize", True)
    norm = {} if norm is True else (dict(norm) if isinstance(norm, dict) else None)
    venv = VecMonitor(venv)
    weight, fail = float(hp.get("action_rate_weight", 0.0)), float(hp.get("failure_penalty", 0.0))
    if weight > 0 or fail > 0:  # eval envs: no shaping, same chain (SB3 syncs VecNormalize along it)
        venv = VecRewardShaping(venv, weight, fail) if training else VecRewardShaping(venv)
    if float(hp.get("precision_weight", 0.0)) > 0:  # agents.training.precision; eval envs: weight 0
        from agents.training.precision import VecPrecisionReward

        weight = float(hp["precision_weight"]) if training else 0.0
        venv = VecPrecisionReward(venv, weight, float(hp.get("precision_scale", 0.05)))
    if hp.get("features") is not None:
        venv = VecFeatures(venv, names, hp["features"])
    venv = VecHistory(venv, length=history)
    if norm is None:
        return venv
    if training:
        return VecNormalize(venv, gamma=gamma, **{"norm_obs": True, "norm_reward": True, **norm})
    return VecNormalize(venv, training=False, norm_obs=norm.get("norm_obs", True), norm_reward=False)


# ------------------------------------------------------------------------- the run's pieces
@dataclass
class Setup:
    """The hyperparameters, sizes and training envs of a run (:func:`setup`)."""

    hp: dict[str, Any]
    """the file's flat hyperparameters (without the ``overrides``)"""
    kwargs: dict[str, Any]
    """the algorithm's keyword arguments (the file's with the ``overrides``)"""
    n_envs: int
    history: int
    total: int
    """the run's total env steps"""
    gamma: float
    names: tuple[str, ...]
    """the observation entries"""
    raw: Any
    """the training VecEnv before the wrappers"""
    venv: Any
    """the training VecEnv the model steps (wrapped)"""


def setup(args: TrainArgs, checkpoint=None) -> Setup:
    """The run's hyperparameters, sizes and training envs; with a ``checkpoint``
    (:class:`agents.training.resume.Checkpoint`) the VecNormalize statistics it holds."""
    from agents.training.precision import KEYS as PRECISION_KEYS

    hp = load_hyperparams(args.algo, args.env, args.hyperparams)
    hp.update({k: v for k, v in args.overrides.items() if k in PRECISION_KEYS})  # --set may give them
    n_envs = int(args.n_envs or hp.get("n_envs", 8))
    history = int(args.history or hp.get("history", 4))
    total = int(args.total_timesteps or float(hp.get("n_timesteps", 100_000)))
    kwargs = algo_kwargs({**hp, **args.overrides}, args.algo)
    gamma = float(kwargs.get("gamma", 0.99))
    names = observation_names(args)
    raw = make_train_env(args, n_envs, hp)
    venv = wrap(raw, hp, history, gamma, names=names)
    if checkpoint is not None and checkpoint.vecnormalize is not None:
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize.load(str(checkpoint.vecnormalize), venv.venv)
    return Setup(hp, kwargs, n_envs, history, total, gamma, names, raw, venv)


def _algo_class(algo: str):
    if algo == "ppo_lstm":
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError as exc:
            raise ValueError("algo 'ppo_lstm' is sb3-contrib's RecurrentPPO, which is not installed: "
                             'pip install "vfl-env[train]" (it includes sb3-contrib)') from exc
        return RecurrentPPO
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


def new_model(args: TrainArgs, s: Setup):
    """A fresh model of ``args.algo`` on ``s.venv``; ``ValueError`` if SB3 refuses the settings (its
    warnings are shown only once the settings are accepted)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = _algo_class(args.algo)(s.hp.get("policy", "MlpPolicy"), s.venv, seed=args.seed,
                                           device="cpu", verbose=args.verbose, **s.kwargs)
        except (AssertionError, TypeError, ValueError) as exc:  # SB3 checks its settings with asserts
            s.venv.close()
            raise ValueError(f"{args.algo.upper()} refused its settings (the hyperparameter file and "
                             f"--set {args.overrides or {}}): {exc}") from exc
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return model


def load_model(args: TrainArgs, s: Setup, checkpoint) -> tuple[Any, dict[str, Any] | None]:
    """The model of ``checkpoint`` on ``s.venv`` and the state it saved beside it (None: an older
    checkpoint without one, whose envs restart their episodes)."""
    from agents.training.checkpoints import load_state

    state = load_state(checkpoint.model)
    model = _algo_class(args.algo).load(checkpoint.model, env=s.venv, device="cpu", force_reset=state is None)
    return model, state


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


def attach_logger(model, args: TrainArgs, s: Setup, save: Path, resumed: bool) -> None:
    """Give ``model`` its logger in ``save`` and its ``vfl_meta`` (what :mod:`agents.policies.sb3`
    reads back: observation names, history, the settings an env must match)."""
    suffix = f"_from_{int(model.num_timesteps)}" if resumed else ""
    model.set_logger(_logger(save, args.tensorboard, args.verbose, suffix))
    hp = s.hp
    model.vfl_meta = {
        "format": 1,
        "algo": args.algo,
        "env": args.env,
        "observation_names": list(s.names),
        "history": s.history,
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


def checkpoint_callback(every: int, folder: Path, extra=None):
    """The checkpoint callback of a run (:class:`agents.training.checkpoints.RolloutCheckpoint`)."""
    from agents.training.checkpoints import RolloutCheckpoint

    return RolloutCheckpoint(every, folder, extra)


@dataclass
class Callbacks:
    """The callbacks of a run (None: not enabled) and the eval env they own."""

    redraw: Any = None
    checkpoint: Any = None
    evaluation: Any = None
    eval_env: Any = None
    freeze: Any = None
    validation: Any = None

    def as_list(self) -> list[Any] | None:
        """For ``learn``: re-draw, checkpoints, evaluation, normaliser freeze, validation, in that order
        (None if there is none)."""
        return [c for c in (self.redraw, self.checkpoint, self.evaluation, self.freeze, self.validation)
                if c is not None] or None

    def close(self) -> None:
        if self.eval_env is not None:
            self.eval_env.close()


def make_callbacks(args: TrainArgs, s: Setup, save: Path) -> Callbacks:
    """The scenario re-draw (one follower, ``scenarios.redraw_every``), the held-out evaluation
    (``eval_freq``, its env seeded ``seed + 100000``) and the checkpoints (``checkpoint_freq``)."""
    out = Callbacks()
    redraw_every = scenario_layout(s.hp, s.n_envs)[2] if args.env == "single" else 0
    if redraw_every:
        from agents.training.scenario_env import RedrawCallback

        out.redraw = RedrawCallback(s.raw, redraw_every)
    if args.eval_freq:
        from stable_baselines3.common.callbacks import EvalCallback

        out.eval_env = wrap(make_eval_env(args), s.hp, s.history, s.gamma, training=False, names=s.names)
        out.eval_env.seed(args.seed + 100_000)
        out.evaluation = EvalCallback(out.eval_env, n_eval_episodes=args.eval_episodes,
                                      eval_freq=max(args.eval_freq // s.venv.num_envs, 1),
                                      log_path=str(save / "eval"), deterministic=True, verbose=args.verbose)
    if args.checkpoint_freq:
        from agents.training.checkpoints import env_state

        def extra() -> dict[str, Any]:  # what a resumed run needs besides the model and its env
            return {"redraw_rollouts": out.redraw.rollouts if out.redraw is not None else None,
                    "eval_env": env_state(out.eval_env) if out.eval_env is not None else None}

        out.checkpoint = checkpoint_callback(args.checkpoint_freq, save / "checkpoints", extra)
    if s.hp.get("freeze_normalizer_at"):
        from agents.training.precision import FreezeNormalizer

        out.freeze = FreezeNormalizer(int(s.hp["freeze_normalizer_at"]))
    if args.val_freq:
        out.validation = validation_callback(args, save, s.total, s.n_envs)
    return out


def validation_callback(args: TrainArgs, save: Path, total: int, n_envs: int):
    """The validation callback of a run (:class:`agents.training.validation.ValidationCallback`): the
    run's leader mix, a validation seed that no training draw of this run uses."""
    from agents.training.validation import (
        VALIDATION_SEED,
        ValidationCallback,
        check_disjoint,
        validation_scenarios,
    )

    check_disjoint(VALIDATION_SEED, args.seed, total // n_envs + 1)  # a draw takes >= 1 step per env
    mix = training_mix(args)
    scenarios = validation_scenarios(args.val_episodes, VALIDATION_SEED, *(mix or (None, None)))
    return ValidationCallback(args.val_freq, save, scenarios, obs_config(args))
