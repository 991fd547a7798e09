"""Train followers with Ray RLlib's PPO: ``vfl train --backend rllib``, ``main(RLlibTrainArgs())``.

One PPO policy (RLModule ``"shared"``) drives every follower of the formation env (parameter sharing, as
the SB3 backend's ``--env formation``), on the SB3 backend's training distribution
(the scenarios :func:`agents.training.build.formation_scenarios` draws for the seed, dealt over the
envs as :mod:`agents.training.rllib.env` says) and its PPO hyperparameters
(``agents/hyperparams/rllib_ppo.yml``, entry ``vfl_env/formation_v1``: gamma, GAE lambda, learning rate,
clip range, epochs, minibatch, [64, 64] tanh network); ``overrides`` replaces any ``PPOConfig.training``
keyword. Differences from the SB3 backend: the policy sees the current observation only (no history
frames) and observations and rewards are not normalised.
``env="single"`` trains one follower on ``"vfl_env:vfl_env/FollowTheLeader-v1"`` with the
``random`` maneuver at the slot, ``dt``, noise and dropout of the seed's first training scenario (the id
form cannot deal several; :func:`single_env_config`), module ``"default_policy"``.

Ray: ``address=None`` starts a private one-machine instance (CPUs: the machine's, at least one per
env runner and learner); ``address="HOST:PORT"`` joins a cluster started with ``ray start --head``.
Env runners (``env_runners``, 0: sample in the driver), envs per runner and learners (``learners``,
0: learn in the driver) are RLlib's ``num_env_runners``, ``num_envs_per_env_runner`` and
``num_learners``.

Output in ``save_dir``: ``checkpoint/`` (``Algorithm.save_to_path``, with ``vfl_meta.json``; give it
to ``resume`` to continue, or to ``vfl evaluate --policies rllib:SAVE_DIR``), ``checkpoints/iter_K``
every ``checkpoint_freq`` iterations, ``progress.jsonl`` (one line per iteration: steps, env and
follower steps/s, sampling and learning time), ``train_summary.json`` and, unless ``eval_seeds=0``,
``evaluation.json``: the held-out maneuvers scored by :func:`agents.benchmark.harness.run` (the harness of
``vfl evaluate``) with the ``rllib:`` spec of the final checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.common.jsonable import jsonable
from agents.common.paths import write_json, write_text

__all__ = ["RLlibTrainArgs", "main", "build_config", "single_env_config", "RLLIB_ENVS"]

#: ``rllib_env`` choices: RLlib's PettingZoo wrapper, B formations of FormationVectorEnv per env, or
#: ``auto``: ``vector`` where vfl_env has FormationVectorEnv (2-3x the follower steps/s of
#: ``pettingzoo`` in PPO here, docs/rllib.md), else ``pettingzoo``
RLLIB_ENVS = ("auto", "pettingzoo", "vector")


@dataclass
class RLlibTrainArgs:
    """Settings of one RLlib run (``vfl train --backend rllib --help`` lists the same, as flags)."""

    env: str = "formation"
    """``formation`` (N followers, one shared policy) or ``single`` (one follower)."""
    rllib_env: str = "auto"
    """Formation env kind: ``pettingzoo`` (ParallelPettingZooEnv), ``vector`` (FormationVectorEnv) or
    ``auto`` (``vector`` if vfl_env has it, else ``pettingzoo``)."""
    copies: int = 8
    """Formations per env with ``rllib_env="vector"``."""
    n_followers: int = 3
    """Followers per formation."""
    formation: str = "chain"
    """``chain`` or ``wedge``."""
    sensing: str = "pose"
    """Observation kind: ``pose``, ``position`` or ``panoramic``."""
    leader_velocity: str = "hidden"
    """``hidden`` (vision only) or ``known``."""
    env_runners: int = 0
    """Remote env runners (0: sample in the driver process)."""
    envs_per_runner: int = 1
    """Envs each runner steps."""
    learners: int = 0
    """Remote learners (0: learn in the driver process)."""
    address: str | None = None
    """Ray cluster to join, ``HOST:PORT`` (None: a private instance on this machine)."""
    iterations: int | None = None
    """PPO iterations; None: until ``total_timesteps``."""
    total_timesteps: int | None = None
    """Follower steps (summed over agents and envs, as the SB3 backend counts); None with
    ``iterations`` None: the hyperparameter file's ``n_timesteps``."""
    train_batch: int | None = None
    """Env steps per iteration (RLlib's ``train_batch_size_per_learner``; one env step moves every
    live follower of the env, of all ``copies`` with ``rllib_env="vector"``); None: the file's
    ``n_steps * n_envs`` formation steps (divided by ``copies`` for ``vector``)."""
    seed: int = 0
    """Seeds RLlib (module weights, env resets) and the evaluation."""
    save_dir: str = "runs/rllib"
    """Where the checkpoint, logs and evaluation go."""
    resume: str | None = None
    """A checkpoint (or run directory) to restore weights, optimiser and counters from."""
    checkpoint_freq: int = 0
    """Also keep ``checkpoints/iter_K`` every this many iterations (0: only the final one)."""
    eval_seeds: int = 5
    """Seeds of the held-out evaluation at the end (0: none)."""
    eval_noise: tuple[float, ...] = (0.0, 1.0)
    """Pixel-noise levels of the held-out evaluation."""
    eval_max_steps: int | None = None
    """Episode length of the evaluation (None: the env's 30 s)."""
    threads: int = 1
    """torch CPU threads of the driver (learner)."""
    progress_bar: bool = True
    """Print one line per iteration."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """``PPOConfig.training`` keywords that replace the defaults (e.g. ``{"lr": 1e-3}``)."""


def _check(args: RLlibTrainArgs) -> None:
    if args.env not in ("formation", "single"):
        raise ValueError(f"env must be 'formation' or 'single', got {args.env!r}")
    if args.rllib_env not in RLLIB_ENVS:
        raise ValueError(f"rllib_env must be one of {RLLIB_ENVS}, got {args.rllib_env!r}")
    for name in ("env_runners", "learners", "checkpoint_freq", "eval_seeds"):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    for name in ("envs_per_runner", "copies", "n_followers", "threads"):
        value = getattr(args, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    for name in ("iterations", "total_timesteps", "train_batch", "eval_max_steps"):
        value = getattr(args, name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise ValueError(f"{name} must be None or an integer >= 1, got {value!r}")
    if args.address is not None and not args.address.strip():
        raise ValueError(f"address must be HOST:PORT or None, got {args.address!r}")
    if args.env == "formation" and args.rllib_env == "vector":
        from agents.training.rllib.env import vector_env_available

        if not vector_env_available():
            raise ValueError("rllib_env='vector' needs vfl_env.FormationVectorEnv, which this vfl_env "
                             "does not have; use rllib_env='pettingzoo'")


def resolve_env(args: RLlibTrainArgs) -> RLlibTrainArgs:
    """``args`` with ``rllib_env="auto"`` replaced by the kind it means here."""
    if args.rllib_env != "auto":
        return args
    from agents.training.rllib.env import vector_env_available

    return dataclasses.replace(args, rllib_env="vector" if vector_env_available() else "pettingzoo")


def _hyperparams() -> dict[str, Any]:
    """The backend's PPO settings: ``agents/hyperparams/rllib_ppo.yml`` (ppo.yml's formation entry
    before it took the single follower's recipe, which this backend does not build)."""
    from agents.training.zoo import default_hyperparams_path, load_hyperparams

    return load_hyperparams("ppo", "formation", default_hyperparams_path("ppo").with_name("rllib_ppo.yml"))


def single_env_config(args: RLlibTrainArgs) -> dict[str, Any]:
    """``env="single"``'s ``env_config``: the ``random`` leader at the slot, ``dt``, pixel noise and dropout
    of the first of the seed's training scenarios (:func:`agents.training.rllib.env.training_groups`;
    plain values, for remote runners), so that no held-out slot is trained on."""
    from agents.training.rllib.env import training_groups
    from agents.training.scenario_env import draw_seed

    first = training_groups(draw_seed(args.seed, 0), n_followers=1)[0]
    return {"sensing": args.sensing, "leader_velocity": args.leader_velocity, "maneuver": "random",
            **{k: (tuple(float(x) for x in v) if k == "desired" else float(v))
               for k, v in first.items() if k in ("desired", "dt", "noise_std", "dropout")}}


def build_config(args: RLlibTrainArgs):
    """The ``PPOConfig`` of a run (envs registered first)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    from agents.training.rllib import env as renv

    args = resolve_env(args)
    renv.register()
    hp = _hyperparams()
    net = hp.get("policy_kwargs", {}) or {}
    # default: n_steps * n_envs formation steps per iteration, whichever env kind carries them
    batch = args.train_batch or max(int(hp["n_steps"]) * int(hp["n_envs"]) // _copies_per_env(args), 1)
    training = {
        "train_batch_size_per_learner": batch,
        "minibatch_size": min(int(hp["batch_size"]), batch),
        "num_epochs": int(hp["n_epochs"]),
        "gamma": float(hp["gamma"]),
        "lambda_": float(hp["gae_lambda"]),
        "lr": float(hp["learning_rate"]),
        "clip_param": float(hp["clip_range"]),
        "entropy_coeff": float(hp["ent_coef"]),
        "grad_clip": float(hp["max_grad_norm"]),
        **args.overrides,
    }
    act = net.get("activation_fn", "tanh")  # a name, or the torch class the zoo-form file names
    model = DefaultModelConfig(fcnet_hiddens=list(net.get("net_arch", [64, 64])),
                               fcnet_activation=(act if isinstance(act, str) else act.__name__).lower())
    config = PPOConfig()
    if args.env == "single":
        config = config.environment(renv.SINGLE_ENV, env_config=single_env_config(args))
    else:
        name = renv.ENV_KINDS[args.rllib_env]
        config = config.environment(name, env_config=renv.env_config(
            n_followers=args.n_followers, formation=args.formation, sensing=args.sensing,
            leader_velocity=args.leader_velocity, envs_per_runner=args.envs_per_runner,
            copies=args.copies, seed=args.seed))
        config = config.multi_agent(policies={"shared"}, policy_mapping_fn=_to_shared)
    return (config
            .env_runners(num_env_runners=args.env_runners, num_envs_per_env_runner=args.envs_per_runner)
            .learners(num_learners=args.learners)
            .training(**training)
            .rl_module(model_config=model)
            .debugging(seed=args.seed, log_level="WARN"))


def _to_shared(agent_id, episode, **kwargs) -> str:
    return "shared"


def _init_ray(args: RLlibTrainArgs) -> None:
    import ray

    if ray.is_initialized():
        return
    quiet = {"include_dashboard": False, "logging_level": "WARNING", "log_to_driver": False}
    if args.address:
        ray.init(address=args.address, **{k: v for k, v in quiet.items() if k != "include_dashboard"})
        return
    need = args.env_runners + args.learners
    # address="local": always a new private instance, never a cluster that `ray start` left running here
    ray.init(address="local", num_cpus=max(os.cpu_count() or 1, need, 1), **quiet)


def _meta(args: RLlibTrainArgs) -> dict[str, Any]:
    from vfl_env.sim.config import make_config
    from vfl_env.sim.world import observation_names

    names = observation_names(make_config(sensing=args.sensing, leader_velocity=args.leader_velocity))
    return {"format": 1, "backend": "rllib", "algo": "ppo", "env": args.env,
            "rllib_env": args.rllib_env if args.env == "formation" else None,
            "module_id": "shared" if args.env == "formation" else "default_policy",
            "observation_names": list(names), "history": 0, "sensing": args.sensing,
            "leader_velocity": args.leader_velocity, "n_followers": args.n_followers,
            "formation": args.formation}


def _save(algo, target: Path, meta: dict[str, Any]) -> Path:
    """``algo.save_to_path`` into a fresh folder next to ``target``, then swapped in (never half-written)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}."))
    algo.save_to_path(str(tmp))
    write_json(tmp / "vfl_meta.json", meta, indent=2)
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return target


def _steps(result: dict[str, Any]) -> tuple[int, int]:
    """(env steps, follower steps) sampled in this iteration."""
    runners = result.get("env_runners", {})
    env_steps = _count(runners.get("num_env_steps_sampled", 0))
    agents = runners.get("num_agent_steps_sampled", env_steps)
    # per agent id; ids of a restored run that this env does not have report NaN
    agent_steps = sum(_count(v) for v in agents.values()) if isinstance(agents, dict) else _count(agents)
    return env_steps, agent_steps or env_steps


def _count(value: Any) -> int:
    v = float(value)
    return int(v) if math.isfinite(v) else 0


def _copies_per_env(args: RLlibTrainArgs) -> int:
    return args.copies if args.env == "formation" and args.rllib_env == "vector" else 1


def _iteration_row(result: dict[str, Any], done: int, args: RLlibTrainArgs) -> dict[str, Any]:
    """One line of ``progress.jsonl`` from ``algo.train()``'s result (``done``: iterations before it)."""
    env_steps, agent_steps = _steps(result)
    timers = result.get("timers", {})
    wall = float(result.get("time_this_iter_s", 0.0)) or 1e-9
    sample_t = float(timers.get("env_runner_sampling_timer", math.nan))
    return {"iteration": int(result.get("training_iteration", done + 1)),
            "env_steps": env_steps, "follower_steps": agent_steps,
            "formation_steps": env_steps * _copies_per_env(args),
            "iter_s": round(wall, 3), "sample_s": round(sample_t, 3),
            "learn_s": round(float(timers.get("learner_update_timer", math.nan)), 3),
            "env_steps_per_s": round(env_steps / wall, 1),
            "follower_steps_per_s": round(agent_steps / wall, 1),
            "episode_return_mean": _num(result.get("env_runners", {}).get("episode_return_mean"))}


def _cluster(args: RLlibTrainArgs, rows: list[dict[str, Any]], runner_nodes: list) -> dict[str, Any]:
    """The summary's throughput medians and where the run ran (Ray nodes, env runners, learners)."""
    import ray

    return {
        "follower_steps_per_s_median": _median([r["follower_steps_per_s"] for r in rows]),
        "env_steps_per_s_median": _median([r["env_steps_per_s"] for r in rows]),
        "env_runners": args.env_runners, "envs_per_runner": args.envs_per_runner, "learners": args.learners,
        "ray_address": args.address or "local",
        "ray_nodes": len([n for n in ray.nodes() if n.get("Alive")]),
        "env_runner_nodes": len(runner_nodes),
    }


def main(args: RLlibTrainArgs) -> dict[str, Any]:
    """Train, checkpoint and evaluate; returns the summary (also in ``save_dir/train_summary.json``)."""
    _check(args)
    args = resolve_env(args)
    from agents.training.rllib import loopback_if_local

    loopback_if_local(args.address)
    import ray  # noqa: F401  (after loopback_if_local and before torch, as it always was)
    import torch

    from agents.policies.rllib import find_checkpoint

    torch.set_num_threads(args.threads)
    total = args.total_timesteps
    if total is None and args.iterations is None:
        total = int(float(_hyperparams().get("n_timesteps", 1e6)))
    save = Path(args.save_dir)
    save.mkdir(parents=True, exist_ok=True)
    meta = _meta(args)
    _init_ray(args)
    algo = build_config(args).build_algo()
    rows: list[dict[str, Any]] = []
    try:
        if args.resume:
            algo.restore_from_path(str(find_checkpoint(args.resume).resolve()))
        agent_total = env_total = 0
        start = time.perf_counter()
        log = save / "progress.jsonl"
        lines = []
        while args.iterations is None or len(rows) < args.iterations:
            if total is not None and agent_total >= total:
                break
            row = _iteration_row(algo.train(), len(rows), args)
            env_total += row["env_steps"]
            agent_total += row["follower_steps"]
            rows.append(row)
            lines.append(json.dumps(row))
            write_text(log, "\n".join(lines) + "\n")
            if args.progress_bar:
                print(f"rllib iter {row['iteration']}: {agent_total} follower steps, "
                      f"{row['follower_steps_per_s']:.0f} follower steps/s, return "
                      f"{row['episode_return_mean']}", flush=True)
            if args.checkpoint_freq and len(rows) % args.checkpoint_freq == 0:
                _save(algo, save / "checkpoints" / f"iter_{row['iteration']:04d}", meta)
        wall_total = time.perf_counter() - start
        ckpt = _save(algo, save / "checkpoint", meta)
        runner_nodes = sorted(set(algo.env_runner_group.foreach_env_runner(
            _node_id, local_env_runner=False))) if args.env_runners else []
    finally:
        algo.stop()
    summary = {
        "backend": "rllib", "checkpoint": str(ckpt), "policy_spec": f"rllib:{ckpt}",
        "env": args.env, "rllib_env": args.rllib_env if args.env == "formation" else None, "seed": args.seed,
        "iterations": len(rows), "env_steps": env_total, "follower_steps": agent_total,
        "wall_time_s": round(wall_total, 1), **_cluster(args, rows, runner_nodes),
    }
    if args.eval_seeds:
        summary["evaluation"] = _evaluate(args, ckpt, save)
    write_json(save / "train_summary.json", {"args": dataclasses.asdict(args), "summary": summary}, indent=2)
    return summary


def _node_id(runner) -> str:
    import ray

    return ray.get_runtime_context().get_node_id()


def _evaluate(args: RLlibTrainArgs, ckpt: Path, save: Path) -> dict[str, Any]:
    """The held-out maneuvers through the ``vfl evaluate`` harness, with the final checkpoint."""
    from agents.benchmark.distribution import HELD_OUT_MANEUVERS
    from agents.benchmark.harness import run

    config = {"sensing": args.sensing, "leader_velocity": args.leader_velocity}
    if args.eval_max_steps is not None:
        config["max_steps"] = args.eval_max_steps
    n = args.n_followers if args.env == "formation" else 1
    bench = run([f"rllib:{ckpt}"], HELD_OUT_MANEUVERS, seeds=range(args.eval_seeds),
                noise_levels=args.eval_noise, n_followers=n, formation=args.formation, progress=False,
                **config)
    bench.write_json(save / "evaluation.json")
    table = bench.rms_table()
    if args.progress_bar:
        print(bench.markdown(), flush=True)
    return {"file": str(save / "evaluation.json"), "rms_table": jsonable(table)}


def _median(values: list[float]) -> float | None:
    return round(statistics.median(values), 1) if values else None


def _num(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return round(v, 4) if math.isfinite(v) else None
