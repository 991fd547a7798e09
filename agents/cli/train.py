"""``vfl train``: train a learned follower with Stable-Baselines3 (PPO, SAC or TD3).

One follower on the single env, or N followers with parameter sharing on the PettingZoo env
(``--env formation``).  Hyperparameters come from ``agents/hyperparams/{algo}.yml`` (RL-Zoo style);
flags override them, and ``--set KEY=VALUE`` (repeatable) any algorithm keyword.  The training
distribution (random leader maneuvers, speeds, turn rates, slots and pixel noise) never contains the
held-out maneuvers paper, weave, figure_eight and stop_and_go; --maneuvers sets the leaders instead
(random: that random leader; built-in names that are not held out; module:function or
file.py:function from the current folder), drawn per
scenario by --maneuver-weights.  --gap NAME=LOW:HIGH ... draws reality-gap env keywords (latency_steps,
latency_jitter: integers; actuator_tau, accel_max, slip_std: one value for both channels;
calibration_error) uniformly per scenario: domain randomisation, off by default (single env only).
The same --seed gives identical parameters.  At the end it prints
the held-out score: the model next to observer-tuned on the held-out maneuvers x slots, noise-free
and at 1 px, with --eval-seeds seeds (0: skip).  --resume, --eval-seeds, --eval-noise and --eval-max-steps
apply to both backends.

Examples (the first is the shipped follower, see agents/pretrained/MODEL_CARD.md):

    vfl train --algo ppo --seed 0 --save-dir runs/ppo
    vfl train --maneuvers random circle mymod:zigzag --maneuver-weights 2 1 1 --save-dir runs/mix
    vfl train --gap latency_steps=0:4 actuator_tau=0:0.3 slip_std=0:0.1 calibration_error=0:0.1 \
        --save-dir runs/dr    # domain randomisation over the reality gap
    vfl train --algo sac --set learning_rate=0.001 --set batch_size=256 --save-dir runs/sac
    vfl train --checkpoint-freq 50000 --save-dir runs/long      # interrupted? then:
    vfl train --resume runs/long

An existing non-empty --save-dir is refused unless --overwrite, which (once every setting has been
accepted) removes the files an earlier vfl train run wrote there (model.zip, vecnormalize.pkl,
train_args.json, held_out.json, checkpoints/, eval/, logs/, tb/) and keeps any others.  A run trained
with --checkpoint-freq N can be continued after an interruption with --resume SAVE_DIR to the same
total; it ends with exactly the parameters the uninterrupted run would have had.  Its train_args.json
gives every setting: only --no-progress-bar, --verbose and --json may be given along with --resume, any
other flag with a value that differs from the stored one is refused.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

#: TrainArgs fields of the flags whose dest is another name
_FIELDS = {"set": "overrides", "no_progress_bar": "progress_bar"}


def _overrides(items: list[str] | None) -> dict:
    from agents.cli.options import parse_settings

    try:
        return parse_settings(items, flag="--set")
    except ValueError as exc:
        raise SystemExit(f"vfl train: {exc}") from exc


def parse_gap(items: list[str] | None, flag: str = "--gap") -> dict[str, tuple]:
    """``{NAME: (low, high)}`` from ``NAME=LOW:HIGH`` items (integers stay integers); ``ValueError``
    naming the flag and the item.  The ranges themselves are checked by
    :func:`agents.benchmark.distribution.check_gap`."""
    from agents.benchmark.distribution import check_gap

    out: dict[str, tuple] = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        name = name.strip()
        parts = text.split(":")
        try:
            if not sep or not name or len(parts) != 2:
                raise ValueError
            bounds = tuple(int(p) if p.strip().lstrip("-").isdigit() else float(p) for p in parts)
        except ValueError:
            raise ValueError(f"{flag} takes NAME=LOW:HIGH (e.g. latency_steps=0:4), got {item!r}") from None
        if name in out:
            raise ValueError(f"{flag} gives {name!r} twice ({item!r}); give each keyword once")
        out[name] = bounds
    for item, (name, bounds) in zip(items or (), out.items()):
        try:
            check_gap({name: bounds})
        except ValueError as exc:
            raise ValueError(f"{flag} {item!r}: {exc}") from None
    return out


def add_parser(sub) -> None:
    from agents.cli.options import SET_HELP
    from agents.training.train import ALGOS, TrainArgs

    d = TrainArgs()
    p = sub.add_parser("train", help="train an SB3 follower (PPO, SAC, TD3)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--algo", choices=ALGOS, default=d.algo, help="algorithm (default %(default)s)")
    p.add_argument("--env", choices=("single", "formation"), default=d.env,
                   help="one follower, or N with parameter sharing (default %(default)s)")
    p.add_argument("--total-timesteps", type=int, default=None,
                   help="env steps (default: n_timesteps of the hyperparameter file)")
    p.add_argument("--seed", type=int, default=d.seed, help="random seed (default %(default)s)")
    p.add_argument("--hyperparams", metavar="YML", default=None,
                   help="RL-Zoo-style file (default agents/hyperparams/ALGO.yml)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel envs / copies (default: from file)")
    p.add_argument("--history", type=int, default=None,
                   help="frames of observation and action history (default: from file)")
    _add_env_flags(p, d)
    _add_folder_flags(p, d)
    _add_eval_flags(p, d)
    p.add_argument("--tensorboard", action="store_true", help="write TensorBoard logs to SAVE_DIR/tb")
    p.add_argument("--no-progress-bar", "--no-progress", dest="no_progress_bar",
                   action="store_true", help="no progress bar")
    p.add_argument("--threads", type=int, default=d.threads, help="torch threads (default %(default)s)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=None,
                   help=f"algorithm keyword overrides, e.g. --set learning_rate=0.001 --set gamma=0.99 "
                        f"({SET_HELP}; one JSON object is read too)")
    p.add_argument("--verbose", type=int, default=d.verbose, help="SB3 verbosity (default %(default)s)")
    p.add_argument("--json", metavar="PATH", help="also write the run summary as JSON")
    # --- Ray RLlib backend (agents/training/rllib): the flag and its own argument group
    p.add_argument("--backend", choices=("sb3", "rllib"), default="sb3",
                   help="sb3: Stable-Baselines3 (the flags above); rllib: Ray RLlib PPO, one machine or a "
                        "cluster (the group below) (default %(default)s)")
    from agents.training.rllib.cli import add_arguments as add_rllib_arguments

    add_rllib_arguments(p)
    _record_given(p)


def _add_env_flags(p, d) -> None:
    """The env and the training distribution."""
    p.add_argument("--sensing", choices=("pose", "position", "panoramic"), default=d.sensing,
                   help="observation kind (default %(default)s)")
    p.add_argument("--leader-velocity", choices=("hidden", "known"), default=d.leader_velocity,
                   help="is the leader's (v, w) observed (default %(default)s)")
    p.add_argument("--n-followers", type=int, default=d.n_followers,
                   help="followers per copy with --env formation (default %(default)s)")
    p.add_argument("--formation", choices=("chain", "wedge"), default=d.formation,
                   help="formation with --env formation (default %(default)s)")
    p.add_argument("--maneuvers", nargs="+", metavar="SPEC", default=list(d.maneuvers),
                   help="the leaders of the training distribution, one drawn per scenario: random (the "
                        "random leader, the default), a built-in name that is not held out (straight, "
                        "circle) or module:function (default: random)")
    p.add_argument("--maneuver-weights", nargs="+", type=float, metavar="W", default=None,
                   help="one positive weight per --maneuvers entry (default: equal)")
    p.add_argument("--gap", nargs="+", metavar="NAME=LOW:HIGH", default=None,
                   help="reality-gap env keywords drawn uniformly per training scenario (domain "
                        "randomisation; --env single), e.g. latency_steps=0:4 actuator_tau=0:0.3 "
                        "(default: none)")


def _add_folder_flags(p, d) -> None:
    """The run folder: where, overwriting, resuming, checkpoints."""
    p.add_argument("--save-dir", default=d.save_dir,
                   help="output directory; an existing non-empty one is refused unless --overwrite "
                        "(default %(default)s)")
    p.add_argument("--overwrite", action="store_true",
                   help="write into an existing non-empty --save-dir: the previous run's vfl train files "
                        "there are removed first, other files are kept")
    p.add_argument("--resume", metavar="DIR", default=None,
                   help="continue an interrupted run: an SB3 run folder (its train_args.json gives every "
                        "other setting; only --no-progress-bar, --verbose and --json may be given too), "
                        "or with --backend rllib a checkpoint or run directory")
    p.add_argument("--checkpoint-freq", type=int, default=d.checkpoint_freq,
                   help="checkpoint every N env steps, 0: none (default %(default)s)")


def _add_eval_flags(p, d) -> None:
    """The held-out evaluation during the run and the score at its end."""
    p.add_argument("--eval-freq", type=int, default=50_000,
                   help="score the held-out maneuvers every N env steps, 0: never (default %(default)s)")
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes,
                   help="episodes per evaluation (default %(default)s)")
    p.add_argument("--val-freq", type=int, default=d.val_freq,
                   help="score the training-side validation set (agents.validation: training-distribution "
                        "scenarios, noise-free and at 1 px) every N env steps into SAVE_DIR/validation.csv "
                        "and keep the best model in SAVE_DIR/best, 0: never (default %(default)s)")
    p.add_argument("--val-episodes", type=int, default=d.val_episodes,
                   help="validation scenarios (default %(default)s)")
    p.add_argument("--eval-seeds", type=int, default=d.eval_seeds,
                   help="seeds of the held-out score printed at the end, 0: none (default %(default)s)")
    p.add_argument("--eval-noise", type=float, nargs="+", default=list(d.eval_noise), metavar="PX",
                   help="pixel noise levels of that score (default %(default)s)")
    p.add_argument("--eval-max-steps", type=int, default=d.eval_max_steps,
                   help="episode length of that score (default: the env's 30 s)")


def _record_given(parser) -> None:
    """Make every option of ``parser`` add its ``dest`` to ``namespace.given_flags`` when it is on the
    command line (so that ``--seed 0`` counts as given even though 0 is the default); ``option_names``
    maps each dest to its flag, for messages."""
    parser.set_defaults(given_flags=frozenset(), option_names={
        a.dest: a.option_strings[-1] for a in parser._actions if a.option_strings})
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        base = type(action)

        def call(self, parser, namespace, values, option_string=None, _base=base):
            namespace.given_flags = namespace.given_flags | {self.dest}
            _base.__call__(self, parser, namespace, values, option_string)

        action.__class__ = type(base.__name__, (base,), {"__call__": call})


def run(args) -> int:
    try:
        gap = parse_gap(args.gap)
    except ValueError as exc:
        raise SystemExit(f"vfl train: {exc}") from exc
    if gap and (args.backend != "sb3" or args.env != "single"):
        raise SystemExit("vfl train: --gap is drawn per scenario of the single-follower training "
                         f"distribution: it needs --backend sb3 --env single, got --backend {args.backend} "
                         f"--env {args.env}")
    if args.backend == "rllib":  # Ray RLlib backend (agents/training/rllib)
        from agents.training.rllib.cli import check_flags
        from agents.training.rllib.cli import run as run_rllib

        try:  # an SB3-only flag would be ignored: refuse it, before Ray starts
            check_flags(args.given_flags, args.option_names, args.rllib_flags)
        except ValueError as exc:
            raise SystemExit(f"vfl train: {exc}") from exc
        return run_rllib(args, _overrides(args.set))
    from agents.cli.extras import require

    require("train", "stable_baselines3", "torch", "yaml")  # one line naming the extra, before any work
    from agents.common.paths import check_output_file, write_json
    from agents.training.resume import run_file
    from agents.training.train import TrainArgs, check_resume, main

    try:  # before any work: a bad --json would otherwise fail only after the whole run
        check_output_file("--json", args.json)
        run = args.resume if args.resume is not None else args.save_dir
        if args.json is not None and run_file(run, args.json):
            raise ValueError(f"--json {args.json!r} is one of the files the run writes in {str(run)!r} "
                             "(model, normaliser, train_args.json, checkpoints, logs, ...); give it another "
                             "path, e.g. next to them as summary.json")
        if args.json is not None and args.hyperparams is not None:
            from agents.common.paths import check_distinct

            check_distinct({"--json": args.json}, {"the --hyperparams file": args.hyperparams})
    except ValueError as exc:
        raise SystemExit(f"vfl train: {exc}") from exc
    fields = {f.name for f in dataclasses.fields(TrainArgs)}
    values = {k: v for k, v in vars(args).items() if k in fields}
    values["progress_bar"] = not args.no_progress_bar
    values["overrides"] = _overrides(args.set)
    values["gap"] = gap
    try:
        if args.resume is not None:  # every other setting from the run's train_args.json
            named = {_FIELDS.get(dest, dest) for dest in args.given_flags}
            given = {k: v for k, v in values.items() if k in named}
            check_resume(args.resume, given)
            values = {**given, "resume": args.resume, "progress_bar": values["progress_bar"],
                      "verbose": args.verbose}
        summary = main(TrainArgs(**values))
    except (ValueError, TypeError) as exc:  # TypeError: a --set key the algorithm does not take
        raise SystemExit(f"vfl train: {exc}") from exc
    print(json.dumps(summary, indent=2))
    if summary.get("held_out"):
        from agents.training.score import score_lines

        print("\n".join(score_lines(summary["held_out"])))
    if args.json:
        write_json(args.json, summary, indent=2)
    return 0
