"""The ``--backend rllib`` flags of ``vfl train`` and their run (no Ray import until the run)."""

from __future__ import annotations

import json

#: the shared ``vfl train`` flags (by argparse dest) the RLlib backend reads; its own group's dests
#: :func:`add_arguments` records as ``rllib_flags``; any other flag given with ``--backend rllib`` is
#: refused (:func:`check_flags`)
SHARED = frozenset({"backend", "total_timesteps", "seed", "save_dir", "sensing", "leader_velocity",
                    "n_followers", "formation", "threads", "set", "resume", "eval_seeds", "eval_noise",
                    "eval_max_steps", "no_progress_bar", "json"})


def check_flags(given: frozenset[str] | set[str], options: dict[str, str], own: frozenset[str]) -> None:
    """``ValueError`` naming the flags of ``given`` (argparse dests) that only the SB3 backend reads
    (``--algo``, ``--maneuvers``, ``--hyperparams``, ...), which ``--backend rllib`` would ignore;
    ``options``: dest -> the flag as typed on the command line; ``own``: the RLlib group's dests."""
    reads = SHARED | set(own)
    unused = sorted(set(given) - reads)
    if unused:
        flags = ", ".join(options.get(d, d) for d in unused)
        raise ValueError(f"{flags} {'is a flag' if len(unused) == 1 else 'are flags'} of the SB3 backend: "
                         "--backend rllib does not read "
                         f"{'it' if len(unused) == 1 else 'them'} (it reads "
                         + ", ".join(options.get(d, d) for d in sorted(reads) if d != "backend")
                         + ")")


def add_arguments(parser) -> None:
    """Add the RLlib flags to ``vfl train``'s parser, as their own group."""
    from agents.training.rllib.train import RLlibTrainArgs

    d = RLlibTrainArgs()
    g = parser.add_argument_group(
        "Ray RLlib backend (--backend rllib; needs the rllib extra)",
        "PPO, one policy shared by the followers. Also read: --total-timesteps (follower steps), --seed, "
        "--save-dir, --sensing, --leader-velocity, --n-followers, --formation, --threads, --set "
        "(PPOConfig.training keywords), --resume (a checkpoint or run directory), --eval-seeds, "
        "--eval-noise, --eval-max-steps, --no-progress-bar, --json; --env is replaced by --rllib-env.")
    g.add_argument("--rllib-env", choices=("auto", "pettingzoo", "vector", "single"), default=d.rllib_env,
                   help="ParallelPettingZooEnv over formation_v1, FormationVectorEnv copies as one "
                        "multi-agent env, auto: vector where vfl_env has it (faster), else pettingzoo; "
                        "or the single-follower env (default %(default)s)")
    g.add_argument("--copies", type=int, default=d.copies,
                   help="formations per env with --rllib-env vector (default %(default)s)")
    g.add_argument("--env-runners", type=int, default=d.env_runners,
                   help="remote env runners, 0: sample in the driver (default %(default)s)")
    g.add_argument("--envs-per-runner", type=int, default=d.envs_per_runner,
                   help="envs per env runner (default %(default)s)")
    g.add_argument("--learners", type=int, default=d.learners,
                   help="remote learners, 0: learn in the driver (default %(default)s)")
    g.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="join this Ray cluster (started with `ray start --head`); default: a private "
                        "one-machine instance")
    g.add_argument("--iterations", type=int, default=None,
                   help="PPO iterations (default: until --total-timesteps)")
    g.add_argument("--train-batch", type=int, default=None,
                   help="env steps per iteration; one env step of --rllib-env vector moves COPIES "
                        "formations (default: n_steps * n_envs of rllib_ppo.yml formation steps)")
    g.add_argument("--checkpoint-iterations", type=int, default=d.checkpoint_freq,
                   help="also keep SAVE_DIR/checkpoints/iter_K every K iterations, 0: only the final "
                        "checkpoint (default %(default)s)")
    parser.set_defaults(rllib_flags=frozenset(a.dest for a in g._group_actions))


def run(args, overrides: dict) -> int:
    """Run ``vfl train --backend rllib`` from parsed ``args``."""
    from agents.training.rllib import loopback_if_local

    loopback_if_local(args.address)
    try:
        import ray.rllib  # noqa: F401
    except ImportError as exc:
        raise SystemExit(f"vfl train --backend rllib needs Ray RLlib ({exc}); install the 'rllib' extra "
                         "in a venv of its own (ray[rllib] pins gymnasium==1.2.2), e.g. `make test-rllib` "
                         "builds .venv-rllib") from exc
    from agents.training.rllib.train import RLlibTrainArgs, main

    single = args.rllib_env == "single"
    values = dict(
        env="single" if single else "formation", rllib_env="pettingzoo" if single else args.rllib_env,
        copies=args.copies, n_followers=args.n_followers, formation=args.formation, sensing=args.sensing,
        leader_velocity=args.leader_velocity, env_runners=args.env_runners,
        envs_per_runner=args.envs_per_runner, learners=args.learners, address=args.address,
        iterations=args.iterations, total_timesteps=args.total_timesteps, train_batch=args.train_batch,
        seed=args.seed, save_dir=args.save_dir, resume=args.resume,
        checkpoint_freq=args.checkpoint_iterations, eval_seeds=args.eval_seeds,
        eval_noise=tuple(args.eval_noise), eval_max_steps=args.eval_max_steps, threads=args.threads,
        progress_bar=not args.no_progress_bar, overrides=overrides)
    try:
        summary = main(RLlibTrainArgs(**values))
    except (ValueError, TypeError) as exc:  # TypeError: a --set key PPOConfig.training does not take
        raise SystemExit(f"vfl train: {exc}") from exc
    print(json.dumps(summary, indent=2))
    if args.json:
        from agents.common.paths import write_json

        write_json(args.json, summary, indent=2)
    return 0
