"""Throughput of every env kind, and of the peers a user would pick instead, in one interleaved run.

Ours (random actions from a fixed bank, ``noise_std = 1`` px and 5 % dropout so that the sensing path
is fully exercised; episodes end and reset as they naturally do, about 60 steps under random actions):

- ``single``: ``gym.make("vfl_env/FollowTheLeader-v1").unwrapped`` stepped in a Python loop;
- ``pettingzoo``: ``formation_v1.parallel_env`` with N followers (agent-steps: one per live agent);
- ``vector``: ``FollowTheLeaderVectorEnv`` at each batch B (NEXT_STEP autoreset);
- ``formation_vector``: ``FormationVectorEnv`` with B copies x N followers, at the main size and at
  every size of the sweep (the plot of cost per agent-step against B * N).

Peers (each only when installed; a missing one is reported as missing), timed alternately with the
row of ours they are compared with:

- Gymnasium ``Pendulum-v1`` raw env (``.unwrapped``)  vs ``single``;
- Gymnasium ``CartPole-v1`` vector env (``vector_entry_point``) at the peer batch  vs ``vector``;
- mpe2 ``simple_spread_v4`` parallel env, N = 3, continuous actions  vs ``pettingzoo``;
- VMAS ``navigation`` on CPU at the main formation size, ``torch.set_num_threads(1)`` (two threads
  swing 10x from run to run on a shared 2-core machine)  vs ``formation_vector``.

Method: each case is built and warmed up once (``first_call_s`` is construction plus the first
step: it includes any JIT compilation), then the number of calls for about ``seconds`` of work is
calibrated; every repeat times that many calls, and the cases are visited round-robin in each of
``repeats`` rounds (ours and its peer back to back), so that the load of a shared machine hits all of
them alike.  Rates are medians over the repeats, with their spread (max - min over median) and each
ours / peer ratio's range over the repeats (:func:`agents.tools.bench_report.variation` sums them up); a
timed run shorter than ``MIN_TRUSTED_S`` is flagged.  Each case's step function is built in
:mod:`agents.tools.bench_cases`.
SB3 PPO training frames per second compares our vector env (through
:class:`agents.training.vec.VectorEnvAdapter`) and, through
:class:`agents.training.vec.FormationVectorAdapter`, the formation, with ``Pendulum-v1`` in SB3's
``DummyVecEnv``, all with the same PPO settings.

The main job (:func:`main_job`): the default ``vfl evaluate`` (:func:`agents.benchmark.harness.run`
with its defaults: 7 policies x 16 scenarios x 5 seeds x 2 noise levels), or a preset of
:data:`EVALUATE_PRESETS`, timed in this process with ``workers=1`` and with every core, the two
interleaved in each repeat: its wall time, rows (episode records) per second and agent-steps per
second.  The thread scaling of the formation kernel (:func:`thread_scaling`): ``FormationVectorEnv``
at the main size with ``VFL_ENV_THREADS`` = 1, 2, ... (read when ``vfl_env`` is imported, so each
count is timed in a fresh subprocess, the counts interleaved in each repeat), as ratios against the
fewest threads.

(Over ~400 lines: one benchmark: the timing loop of each peer, kept side by side so that they stay
alike.)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from agents.tools.bench_cases import (
    PEERS,
    Step,
    env_config,
    ours_formation_vector,
    ours_pettingzoo,
    ours_single,
    ours_vector,
    peer_available,
    peer_cartpole,
    peer_mpe2,
    peer_pendulum,
    peer_vmas,
    torch_threads,
)

__all__ = ["Case", "Result", "make_cases", "run_cases", "ppo_fps", "main_job", "thread_scaling",
           "max_threads", "run_bench", "PEERS", "peer_available", "MIN_TRUSTED_S", "EVALUATE_PRESETS"]

MIN_TRUSTED_S = 0.2
"""A timed run shorter than this (seconds) is too short to trust: it is flagged with a warning."""


@dataclass
class Case:
    """One timed env: ``build()`` makes it and returns its step function."""

    key: str
    kind: str
    batch: int
    agents: int
    build: Callable[[], Step]
    peer_of: str | None = None
    """For a peer: the ``key`` of our case it is compared with."""
    series: str = ""
    """Plot series (empty: not plotted as a series)."""


@dataclass
class Result:
    key: str
    kind: str
    batch: int
    agents: int
    peer_of: str | None
    series: str
    first_call_s: float
    calls: int
    runs: list[dict[str, float]] = field(default_factory=list)

    @property
    def rate(self) -> float:
        """Median agent-steps per second over the repeats."""
        return statistics.median(r["agent_steps"] / r["seconds"] for r in self.runs)

    @property
    def short(self) -> bool:
        return min(r["seconds"] for r in self.runs) < MIN_TRUSTED_S

    def as_dict(self) -> dict[str, Any]:
        return {"key": self.key, "kind": self.kind, "batch": self.batch, "agents": self.agents,
                "batch_x_agents": self.batch * self.agents, "peer_of": self.peer_of, "series": self.series,
                "first_call_s": self.first_call_s, "calls_per_run": self.calls, "runs": self.runs,
                "agent_steps_per_s": self.rate, "us_per_agent_step": 1e6 / self.rate,
                "too_short": self.short}


# ---------------------------------------------------------------------------------- the cases
def make_cases(vector_batches: Sequence[int] = (1, 64, 1024, 16384), peer_batch: int = 1024,
               formation: tuple[int, int] = (1024, 5), sweep: Sequence[tuple[int, int]] = (),
               n_followers: int = 5, peers: Sequence[str] = PEERS, noise_std: float = 1.0,
               dropout: float = 0.05, seed: int = 0) -> tuple[list[Case], list[str]]:
    """Every case to time, peers next to their row of ours; and the peers that are not installed."""
    cfg = env_config(noise_std, dropout)
    cases = [Case("single", "single", 1, 1, lambda: ours_single(cfg, seed))]
    missing = [p for p in peers if not peer_available(p)]
    have = [p for p in peers if p not in missing]
    if "pendulum" in have:
        cases.append(Case("peer/Pendulum-v1", "Gymnasium Pendulum-v1 (raw env)", 1, 1,
                          lambda: peer_pendulum(seed), peer_of="single"))
    cases.append(Case(f"pettingzoo/N={n_followers}", "pettingzoo", 1, n_followers,
                      lambda: ours_pettingzoo(n_followers, cfg, seed)))
    if "mpe2" in have:
        cases.append(Case("peer/mpe2-simple_spread_v4", "mpe2 simple_spread_v4 (parallel)", 1, 3,
                          lambda: peer_mpe2(seed), peer_of=f"pettingzoo/N={n_followers}"))
    for b in sorted(set(vector_batches) | {peer_batch}):
        cases.append(Case(f"vector/B={b}", "vector", b, 1, lambda b=b: ours_vector(b, cfg, seed),
                          series="vector"))
        if b == peer_batch and "cartpole" in have:
            cases.append(Case(f"peer/CartPole-v1/B={b}", "Gymnasium CartPole-v1 (vector env)", b, 1,
                              lambda b=b: peer_cartpole(b, seed), peer_of=f"vector/B={b}"))
    sizes = list(dict.fromkeys([tuple(formation)] + [tuple(s) for s in sweep]))
    for b, n in sizes:
        cases.append(Case(f"formation_vector/{b}x{n}", "formation_vector", b, n,
                          lambda b=b, n=n: ours_formation_vector(b, n, cfg, seed),
                          series=_series(sizes, b, n)))
        if (b, n) == tuple(formation) and "vmas" in have:
            cases.append(Case(f"peer/vmas-navigation/{b}x{n}", "VMAS navigation (CPU, 1 thread)", b, n,
                              lambda b=b, n=n: peer_vmas(b, n, seed), peer_of=f"formation_vector/{b}x{n}"))
    return cases, missing


def _series(sizes: list[tuple[int, int]], b: int, n: int) -> str:
    """Plot line of a FormationVectorEnv size: B varies at this N, else N varies at this B."""
    if sum(m == n for _, m in sizes) >= 2:
        return f"formation_vector, N={n}, B varies"
    if sum(c == b for c, _ in sizes) >= 2:
        return f"formation_vector, B={b}, N varies"
    return f"formation_vector {b}x{n}"


# -------------------------------------------------------------------------------- measurement
def _timed(step: Step, calls: int) -> tuple[int, float]:
    done = 0
    start = time.perf_counter()
    for _ in range(calls):
        done += step()
    return done, time.perf_counter() - start


def run_cases(cases: Sequence[Case], seconds: float = 1.0, repeats: int = 3, warmup: int = 3,
              bar: Any = None) -> list[Result]:
    """Build, warm up and calibrate each case, then time ``repeats`` round-robin rounds."""
    steps, results = [], []
    for case in cases:
        start = time.perf_counter()
        step = case.build()
        step()
        first = time.perf_counter() - start
        for _ in range(warmup):
            step()
        calls, elapsed = 1, _timed(step, 1)[1]
        while elapsed < min(0.05, seconds / 4):  # calibrate on at least 50 ms of work
            calls *= 2
            elapsed = _timed(step, calls)[1]
        n_calls = max(1, round(calls * seconds / max(elapsed, 1e-9)))
        steps.append(step)
        results.append(Result(case.key, case.kind, case.batch, case.agents, case.peer_of, case.series,
                              first, n_calls))
        if bar is not None:
            bar.set_postfix_str(case.key)
    for _ in range(repeats):
        for step, result in zip(steps, results):
            done, elapsed = _timed(step, result.calls)
            result.runs.append({"agent_steps": done, "seconds": elapsed})
            if bar is not None:
                bar.update(1)
    return results


def ppo_fps(steps: int = 4096, n_envs: int = 8, n_followers: int = 4, repeats: int = 3, seed: int = 0,
            bar: Any = None, **config: Any) -> list[dict[str, Any]]:
    """SB3 PPO training frames (agent-steps) per second: our vector env, our formation (parameter
    sharing, ``n_envs // n_followers`` copies), and ``Pendulum-v1`` in ``DummyVecEnv``; interleaved."""
    import gymnasium as gym
    from gymnasium.vector import AutoresetMode
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    from agents.training.vec import FormationVectorAdapter, VectorEnvAdapter
    from vfl_env import FollowTheLeaderVectorEnv, FormationVectorEnv

    copies = max(1, n_envs // n_followers)
    makers = {
        "ppo/vector": lambda: VectorEnvAdapter(FollowTheLeaderVectorEnv(
            num_envs=n_envs, autoreset_mode=AutoresetMode.SAME_STEP, **config)),
        "ppo/formation_vector": lambda: FormationVectorAdapter(FormationVectorEnv(
            num_envs=copies, n_followers=n_followers, autoreset_mode=AutoresetMode.SAME_STEP, **config)),
        "ppo/Pendulum-v1": lambda: DummyVecEnv([lambda: gym.make("Pendulum-v1")] * n_envs),
    }
    runs: dict[str, list[float]] = {k: [] for k in makers}
    slots: dict[str, int] = {}
    with torch_threads(1):
        for _ in range(repeats):
            for key, make in makers.items():
                venv = VecMonitor(make())
                slots[key] = venv.num_envs
                n_steps = max(2, steps // venv.num_envs)
                model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=min(256, n_steps * venv.num_envs),
                            n_epochs=4, seed=seed, device="cpu")
                start = time.perf_counter()
                model.learn(total_timesteps=n_steps * venv.num_envs)
                runs[key].append(model.num_timesteps / (time.perf_counter() - start))
                venv.close()
                if bar is not None:
                    bar.update(1)
    return [{"key": k, "slots": slots[k], "frames": max(2, steps // slots[k]) * slots[k],
             "frames_per_s_runs": v, "frames_per_s": statistics.median(v),
             "peer_of": None if k != "ppo/Pendulum-v1" else "ppo/vector"} for k, v in runs.items()]


#: ``vfl bench --evaluate``: the :func:`agents.benchmark.harness.run` keywords of each preset
#: (``default``: ``vfl evaluate`` with its defaults; ``one-seed``: seed 0, noise-free, a tenth of it)
EVALUATE_PRESETS: dict[str, dict[str, Any]] = {"default": {},
                                               "one-seed": {"seeds": (0,), "noise_levels": (0.0,)}}


def main_job(options: dict[str, Any] | None = None, repeats: int = 3, bar: Any = None) -> dict[str, Any]:
    """Time :func:`agents.benchmark.harness.run` (``options``: its keywords; default: none, i.e. the
    default ``vfl evaluate``) with ``workers=1`` and with every core, interleaved in each of
    ``repeats`` rounds.  One untimed warm-up run of every policy on 2 steps first (imports, JIT
    caches, model files: the start-up a fresh ``vfl evaluate`` adds, reported as ``warmup_s``).

    Returns ``rows`` (episode records of one run), ``agent_steps`` (their steps), ``cores`` and per
    worker count (``runs``) the wall times of the repeats, their median ``seconds``, ``rows_per_s``
    and ``agent_steps_per_s``; ``speedup_runs``: the 1-worker time over the all-core time of each
    round, ``speedup`` their median.
    """
    from agents.benchmark import harness
    from agents.common.parallel import default_workers

    options = dict(options or {})
    if repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    cores = default_workers()
    seeds = list(options.get("seeds", harness.DEFAULT_SEEDS))
    tic = time.perf_counter()
    harness.run(**{**options, "seeds": seeds[:1], "max_steps": 2, "progress": False, "workers": 1})
    warmup = time.perf_counter() - tic
    counts = list(dict.fromkeys([1, cores]))
    seconds: dict[int, list[float]] = {w: [] for w in counts}
    rows = steps = 0
    for _ in range(repeats):
        for w in counts:
            tic = time.perf_counter()
            bench = harness.run(**{**options, "progress": False, "workers": w})
            seconds[w].append(time.perf_counter() - tic)
            rows, steps = len(bench.records), int(sum(r["steps"] for r in bench.records))
            if bar is not None:
                bar.update(1)
    runs = []
    for w in counts:
        median = statistics.median(seconds[w])
        runs.append({"workers": w, "seconds_runs": seconds[w], "seconds": median, "rows_per_s": rows / median,
                     "agent_steps_per_s": steps / median})
    speedup = [a / b for a, b in zip(seconds[1], seconds[cores])]
    return {"options": {k: list(v) if isinstance(v, (tuple, list)) else v for k, v in options.items()},
            "rows": rows, "agent_steps": steps, "cores": cores, "warmup_s": warmup, "repeats": repeats,
            "runs": runs, "speedup_runs": speedup, "speedup": statistics.median(speedup)}


def max_threads() -> int:
    """The most threads ``VFL_ENV_THREADS`` may ask for (numba's ``NUMBA_NUM_THREADS``; 1 without numba)."""
    try:
        import numba
    except ImportError:
        return 1
    return int(numba.config.NUMBA_NUM_THREADS)


def _thread_child(argv: list[str] | None = None) -> None:
    """The subprocess of :func:`thread_scaling`: time one FormationVectorEnv case (its JSON arguments
    in ``argv[0]``) as :func:`run_cases` does, print the run and the thread count vfl_env runs on."""
    from vfl_env.sim.jit import THREADS

    a = json.loads((sys.argv[1:] if argv is None else argv)[0])
    b, n = a["size"]
    case = Case(f"formation_vector/{b}x{n}", "formation_vector", b, n,
                lambda: ours_formation_vector(b, n, a["config"], a["seed"]))
    (result,) = run_cases([case], seconds=a["seconds"], repeats=1)
    print(json.dumps({**result.runs[0], "first_call_s": result.first_call_s, "threads": THREADS}))


def thread_scaling(size: tuple[int, int] = (1024, 5), threads: Sequence[int] = (1, 2), seconds: float = 1.0,
                   repeats: int = 3, config: dict[str, Any] | None = None, seed: int = 0,
                   bar: Any = None) -> dict[str, Any]:
    """Agent-steps per second of ``FormationVectorEnv`` at ``size`` with ``VFL_ENV_THREADS`` = each of
    ``threads``, one fresh subprocess per count and repeat (the counts interleaved in each round).

    Returns per count (``rows``) the runs, the median ``agent_steps_per_s``, the threads the child
    reported (``threads_used``: 1 with the JIT off) and, against the fewest threads, ``ratio`` (of
    the medians) and ``ratio_runs`` (of each round); ``warnings`` when a child ran on fewer threads.
    """
    counts = sorted({int(k) for k in threads})
    limit = max_threads()
    if not counts or counts[0] < 1 or counts[-1] > limit:
        raise ValueError(f"threads must be integers in 1..{limit} (numba's NUMBA_NUM_THREADS), "
                         f"got {threads!r}")
    args = {"size": list(size), "seconds": seconds, "config": config or {}, "seed": seed}
    runs: dict[int, list[dict[str, Any]]] = {k: [] for k in counts}
    for _ in range(repeats):
        for k in counts:
            env = {**os.environ, "VFL_ENV_THREADS": str(k)}
            code = "from agents.tools.bench import _thread_child; _thread_child()"
            out = subprocess.run([sys.executable, "-c", code, json.dumps(args)], env=env, capture_output=True,
                                 text=True)
            if out.returncode != 0:
                raise RuntimeError(f"the VFL_ENV_THREADS={k} timing failed:\n{out.stderr[-2000:]}")
            runs[k].append(json.loads(out.stdout.strip().splitlines()[-1]))
            if bar is not None:
                bar.update(1)
    rows, warnings = [], []
    base = counts[0]

    def rates(k: int) -> list[float]:
        return [r["agent_steps"] / r["seconds"] for r in runs[k]]

    for k in counts:
        used = sorted({r["threads"] for r in runs[k]})
        if used != [k]:
            warnings.append(f"VFL_ENV_THREADS={k} ran on {used} thread(s) (the JIT is off, or numba's "
                            "threading layer refused)")
        ratio_runs = [a / b for a, b in zip(rates(k), rates(base))]
        rows.append({"threads": k, "threads_used": used, "runs": runs[k],
                     "agent_steps_per_s": statistics.median(rates(k)),
                     "too_short": min(r["seconds"] for r in runs[k]) < MIN_TRUSTED_S,
                     "ratio": statistics.median(rates(k)) / statistics.median(rates(base)),
                     "ratio_runs": ratio_runs})
    return {"size": list(size), "batch": size[0], "agents": size[1], "base_threads": base, "rows": rows,
            "repeats": repeats, "warnings": warnings}


def run_bench(seconds: float = 1.0, repeats: int = 3, ppo_steps: int = 4096, ppo_envs: int = 8,
              progress: bool = False, evaluate: str | dict[str, Any] | None = None, evaluate_repeats: int = 3,
              threads: Sequence[int] = (), **case_options: Any) -> dict[str, Any]:
    """Every case of :func:`make_cases`, the PPO comparison, the formation kernel's ``threads``
    scaling (none by default) and the main job ``evaluate`` (a preset of :data:`EVALUATE_PRESETS`,
    a dict of harness keywords, or None: not timed) over ``evaluate_repeats``; the JSON-ready
    results (``thread_scaling`` and ``main_job`` None when not run)."""
    from tqdm import tqdm

    from agents.common.parallel import default_workers
    from agents.tools.bench_report import machine, ratios, variation, warnings_of

    if isinstance(evaluate, str):
        if evaluate not in EVALUATE_PRESETS:
            raise ValueError(f"evaluate must be one of {list(EVALUATE_PRESETS)}, a dict or None, "
                             f"got {evaluate!r}")
        preset, evaluate = evaluate, EVALUATE_PRESETS[evaluate]
    else:
        preset = None if evaluate is None else "custom"
    cases, missing = make_cases(**case_options)
    ppo_runs = 3 * repeats if ppo_steps > 0 else 0
    eval_runs = evaluate_repeats * len({1, default_workers()}) if evaluate is not None else 0
    bar = tqdm(total=len(cases) * repeats + ppo_runs + len(set(threads)) * repeats + eval_runs, desc="bench",
               unit="run", disable=not progress)
    about = machine()
    results = run_cases(cases, seconds=seconds, repeats=repeats, bar=bar)
    cfg = env_config(case_options.get("noise_std", 1.0), case_options.get("dropout", 0.05))
    ppo = ppo_fps(ppo_steps, ppo_envs, repeats=repeats, bar=bar, **cfg) if ppo_steps > 0 else []
    scaling = None
    if threads:
        scaling = thread_scaling(tuple(case_options.get("formation", (1024, 5))), threads, seconds, repeats,
                                 cfg, case_options.get("seed", 0), bar=bar)
    job = None
    if evaluate is not None:
        job = {"preset": preset, **main_job(evaluate, evaluate_repeats, bar=bar)}
    bar.close()
    about["load_1min_at_end"] = machine()["load_1min_at_start"]
    rows = [r.as_dict() for r in results]
    data = {"machine": about, "settings": {"seconds": seconds, "repeats": repeats, "ppo_steps": ppo_steps,
                                           "ppo_envs": ppo_envs, "min_trusted_s": MIN_TRUSTED_S,
                                           "evaluate": preset, "evaluate_repeats": evaluate_repeats,
                                           "threads": sorted(set(threads)),
                                           **{k: list(v) if isinstance(v, (tuple, list)) else v
                                              for k, v in case_options.items()}},
            "rows": rows, "ratios": ratios(rows, ppo), "ppo": ppo,
            "thread_scaling": scaling, "main_job": job,
            "missing_peers": missing,
            "warnings": warnings_of(rows, MIN_TRUSTED_S) + (scaling["warnings"] if scaling else [])}
    data["variation"] = variation(data)
    return data
