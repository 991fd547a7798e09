"""Per-step cost of the env kinds, and a cProfile summary of their step loops (``vfl profile``).

    vfl profile                 # us per step, then the profiles
    vfl profile --no-profile
    vfl profile --no-profile --kernel --scaling --warmup
    vfl profile --vector-ratio  # VectorEnv B=1024 / CartPole only
    vfl profile --gap           # the reality gap's cost, kernel step 1024 x 5, on / off
    vfl profile --threads       # VFL_ENV_THREADS=1 against 2, kernel step 1024 x 5

Numbers in docs/bench/PROFILE.md come from this command.
"""

from __future__ import annotations

import cProfile
import io
import os
import pstats
import subprocess
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np

import vfl_env
from agents.common.paper import PAPER_SLOT
from vfl_env import formation_v1


def _raw_loop(env, a: np.ndarray, steps: int):
    """``steps`` steps of a raw env with the constant action ``a``, reset when an episode ends."""
    env.reset(seed=0)

    def run():
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
    return run, steps


def _batched_loop(env, a: np.ndarray, steps: int):
    """``steps`` calls of a vector env (it resets its sub-envs itself) with the constant actions ``a``."""
    env.reset(seed=0)

    def run():
        for _ in range(steps):
            env.step(a)
    return run, steps


def _single(steps: int):
    return _raw_loop(gym.make("vfl_env/FollowTheLeader-v1").unwrapped, np.zeros(2, dtype=np.float32), steps)


def _vector(b: int, steps: int):
    return _batched_loop(vfl_env.FollowTheLeaderVectorEnv(num_envs=b, max_steps=50),
                         np.zeros((b, 2), dtype=np.float32), steps)


def _formation(n: int, steps: int):
    env = formation_v1.parallel_env(n_followers=n)
    env.reset(seed=0)
    a = np.zeros(2, dtype=np.float32)

    def run():
        for _ in range(steps):
            if not env.agents:
                env.reset()
            env.step({ag: a for ag in env.agents})
    return run, steps


def _cartpole_vector(b: int, steps: int):
    return _batched_loop(gym.make_vec("CartPole-v1", num_envs=b, vectorization_mode="vector_entry_point"),
                         np.zeros(b, dtype=np.int64), steps)


def _simple_spread(steps: int):
    from mpe2 import simple_spread_v4

    env = simple_spread_v4.parallel_env(N=3, max_cycles=10**9, continuous_actions=True)
    env.reset(seed=0)
    acts = {a: np.zeros(env.action_space(a).shape, dtype=np.float32) for a in env.agents}

    def run():
        for _ in range(steps):
            env.step(acts)
    return run, steps


def _pendulum(steps: int):
    # the raw env never ends (its 200-step limit is a wrapper): no reset is ever timed
    return _raw_loop(gym.make("Pendulum-v1").unwrapped, np.zeros(1, dtype=np.float32), steps)


def timed(make, repeats: int = 5) -> tuple[float, float]:
    """(wall, CPU) microseconds per step: the fastest of ``repeats`` runs (this process's CPU time
    is what a shared machine does not steal; the wall time is what a user sees)."""
    run, steps = make()
    run()  # warm-up (JIT, caches)
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        run()
        wall.append((time.perf_counter() - t) / steps * 1e6)
        cpu.append((time.process_time() - c) / steps * 1e6)
    return float(min(wall)), float(min(cpu))


def profile(make, top: int = 12) -> str:
    run, _ = make()
    run()
    prof = cProfile.Profile()
    prof.enable()
    run()
    prof.disable()
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(top)
    return s.getvalue()


def kernel_breakdown(b: int = 1024) -> None:
    """CPU time of World.step alone at batch ``b`` (N = 1), with and without sensing noise, and of
    the observation pass alone."""
    from vfl_env.sim import kernel
    from vfl_env.sim.config import make_config
    from vfl_env.sim.world import World

    def cpu(f, n=300):
        f()
        best = []
        for _ in range(5):
            c = time.process_time()
            for _ in range(n):
                f()
            best.append((time.process_time() - c) / n * 1e6)
        return min(best)

    for kw in ({}, {"noise_std": 1.0, "dropout": 0.05}):
        w = World(make_config(**kw), b)
        w.seed(range(b), range(b))
        w.reset(range(b))
        w.action[:] = 0.1
        us = cpu(lambda w=w: w.step(horizon=10**9))
        print(f"World.step B={b} {kw or 'noise-free'}: {us:.1f} us CPU")
    def observe():
        kernel.observe(*w._args)

    print(f"  of which the observation pass (unwarp, atan2): {cpu(observe):.1f} us CPU")


def vector_ratio(b: int = 1024, rounds: int = 15, steps: int = 100) -> None:
    """VectorEnv at batch ``b`` (noise-free, and the ``vfl bench`` config: 1 px noise, 5 % dropout,
    random actions) against CartPole-v1's vector env, in rounds that interleave the three loops;
    min and median over the rounds of this process's CPU time and of the wall time per step."""
    bank = np.random.default_rng(0).uniform(-1, 1, (16, b, 2)).astype(np.float32)

    def ours(**config):
        env = vfl_env.FollowTheLeaderVectorEnv(num_envs=b, **config)
        env.reset(seed=0)
        count = iter(range(10**12))
        return lambda: env.step(bank[next(count) % 16])

    cart = gym.make_vec("CartPole-v1", num_envs=b, vectorization_mode="vector_entry_point")
    cart.reset(seed=0)
    cart_bank = np.random.default_rng(0).integers(0, 2, (16, b))
    cart_count = iter(range(10**12))
    loops = {"CartPole-v1": lambda: cart.step(cart_bank[next(cart_count) % 16]), "noise-free": ours(),
             "bench config": ours(noise_std=1.0, dropout=0.05)}
    cpu = {k: [] for k in loops}
    wall = {k: [] for k in loops}
    for f in loops.values():
        f()
    for _ in range(rounds):
        for k, f in loops.items():
            t, c = time.perf_counter(), time.process_time()
            for _ in range(steps):
                f()
            cpu[k].append((time.process_time() - c) / steps * 1e6)
            wall[k].append((time.perf_counter() - t) / steps * 1e6)
    for k in loops:
        print(f"B={b} {k:13s} CPU {min(cpu[k]):6.1f} us (median {np.median(cpu[k]):6.1f}), "
              f"wall {min(wall[k]):6.1f} us (median {np.median(wall[k]):6.1f})")
    for k in ("noise-free", "bench config"):
        ratios = [f(cpu["CartPole-v1"]) / f(cpu[k]) for f in (min, np.median)]
        ratios += [f(wall["CartPole-v1"]) / f(wall[k]) for f in (min, np.median)]
        print(f"VectorEnv {k} / CartPole-v1: CPU {ratios[0]:.2f}x (median {ratios[1]:.2f}x), "
              f"wall {ratios[2]:.2f}x (median {ratios[3]:.2f}x)")


#: every reality-gap option on (the levels of the robustness sweeps' middle)
GAP = {"latency_steps": 2, "latency_jitter": 2, "actuator_tau": (0.1, 0.1), "accel_max": (2.0, 4.0),
       "slip_std": (0.05, 0.05), "calibration_error": 0.05}


def gap_ratio(b: int = 1024, n: int = 5, rounds: int = 15, steps: int = 40) -> None:
    """The kernel step (``World.step`` of a ``FormationVectorEnv``, B x N) with every reality-gap
    option on against all off, noise-free and in the bench config (1 px, 5 % dropout), and each option
    alone (noise-free): rounds that interleave all the loops, median and min over the rounds of this
    process's CPU time per step.  Nobody ends (r_max huge, no horizon), so every follower does all
    the work in every step."""
    base = {"r_max": 1e9, "desired": (1.5, 1.0), "maneuver": "weave"}
    bench = {"noise_std": 1.0, "dropout": 0.05}
    cases = {("noise-free", "off"): {}, ("noise-free", "all on"): GAP,
             ("bench config", "off"): bench, ("bench config", "all on"): {**bench, **GAP}}
    for key in GAP:
        alone = {key: GAP[key]}
        if key == "latency_jitter":
            alone["latency_steps"] = GAP["latency_steps"]
        cases[("noise-free", " + ".join(alone))] = alone
    loops = {}
    for label, config in cases.items():
        env = vfl_env.FormationVectorEnv(num_envs=b, n_followers=n, **base, **config)
        env.reset(seed=0)
        env.world.action[:] = np.random.default_rng(0).uniform(-0.5, 0.5, (b, n, 2))
        loops[label] = lambda w=env.world: w.step(horizon=10**9)
    cpu = {k: [] for k in loops}
    for f in loops.values():
        f()
    for _ in range(rounds):
        for k, f in loops.items():
            c = time.process_time()
            for _ in range(steps):
                f()
            cpu[k].append((time.process_time() - c) / steps * 1e6)
    print(f"kernel step, FormationVectorEnv {b} x {n}; all on = {GAP}")
    for (config, what), times in cpu.items():
        off = cpu[(config, "off")]
        print(f"{config:12s} {what:32s} median {np.median(times):8.1f} us (min {min(times):8.1f}): "
              f"{np.median(times) / np.median(off):.2f}x off (min {min(times) / min(off):.2f}x)")


_THREADS_LOOP = """
import sys, time, numpy as np, vfl_env
config = eval(sys.argv[1])
env = vfl_env.FormationVectorEnv(num_envs=1024, n_followers=5, r_max=1e9, desired=(1.5, 1.0),
                                 maneuver="weave", **config)
env.reset(seed=0)
env.world.action[:] = np.random.default_rng(0).uniform(-0.5, 0.5, (1024, 5, 2))
step = lambda: env.world.step(horizon=10**9)
step()
walls = []
for _ in range(5):
    t = time.perf_counter()
    for _ in range(40):
        step()
    walls.append((time.perf_counter() - t) / 40 * 1e6)
print(min(walls), float(np.median(walls)))
"""


def threads(rounds: int = 5) -> None:
    """The kernel step of a ``FormationVectorEnv`` at 1024 x 5 with ``VFL_ENV_THREADS=1`` and ``=2``
    (each a fresh process, as the variable is read at import; ``rounds`` alternating pairs), wall
    time per step (threads share the work: CPU time would add theirs up), min and median."""
    configs = {"noise-free": {}, "bench config": {"noise_std": 1.0, "dropout": 0.05},
               "bench config + gap": {"noise_std": 1.0, "dropout": 0.05, **GAP}}
    for label, config in configs.items():
        wall = {1: [], 2: []}
        for _ in range(rounds):
            for k in (1, 2):
                env = {**os.environ, "VFL_ENV_THREADS": str(k)}
                out = subprocess.run([sys.executable, "-c", _THREADS_LOOP, repr(config)], env=env,
                                     capture_output=True, text=True, check=True)
                wall[k].append(float(out.stdout.split()[1]))
        one, two = np.median(wall[1]), np.median(wall[2])
        print(f"{label:20s} 1 thread: median {one:8.1f} us (min {min(wall[1]):8.1f}), 2 threads: median "
              f"{two:8.1f} us (min {min(wall[2]):8.1f}); speed-up median {one / two:.2f}x "
              f"(min {min(wall[1]) / min(wall[2]):.2f}x)")


def scaling() -> None:
    """Reset and step cost of a PettingZoo chain against N (linear: no N^2 left)."""
    for n in (2000, 4000, 8000, 16000):
        env = formation_v1.parallel_env(n_followers=n, formation="chain", r_max=1e9, desired=PAPER_SLOT)
        env.reset(seed=0)
        t = time.perf_counter()
        env.reset(seed=1)
        reset = time.perf_counter() - t
        acts = {a: np.zeros(2, np.float32) for a in env.agents}
        t = time.perf_counter()
        for _ in range(5):
            env.step(acts)
        step = (time.perf_counter() - t) / 5
        print(f"PettingZoo chain N={n:6d}: reset {reset * 1e3:7.1f} ms, step {step * 1e3:7.1f} ms")


def warmup() -> None:
    """First import + reset + step in a fresh process: cold (empty numba cache) and cached."""
    code = ("import time; t = time.perf_counter(); import numpy as np; import vfl_env; "
            "e = vfl_env.FollowTheLeaderEnv(noise_std=1.0, dropout=0.1, maneuver='random'); "
            "e.reset(seed=0); e.step(np.zeros(2, np.float32)); "
            "print(f'{time.perf_counter() - t:.2f}')")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold (empty cache)", "cached (second process)"):
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                 check=True)
            print(f"import + first reset + step, {label}: {out.stdout.strip()} s")


def run_profile(no_profile: bool = False, with_kernel: bool = False, with_scaling: bool = False,
                with_warmup: bool = False, only_vector_ratio: bool = False, only_gap: bool = False,
                only_threads: bool = False) -> None:
    """Print the per-step costs (and, unless ``no_profile``, the cProfile summaries); the other flags
    add the kernel breakdown, the scaling against N, the JIT warm-up, or run only the vector ratio
    (``only_vector_ratio``), the reality gap's cost (``only_gap``) or the thread scaling
    (``only_threads``)."""
    if only_vector_ratio:
        vector_ratio()
        return
    if only_gap:
        gap_ratio()
        return
    if only_threads:
        threads()
        return
    cases = {
        "Pendulum-v1 raw (peer)": lambda: _pendulum(20000),
        "single env": lambda: _single(20000),
        "mpe2 simple_spread N=3 (peer)": lambda: _simple_spread(1000),
        "PettingZoo N=5": lambda: _formation(5, 5000),
        "CartPole-v1 vector B=1024 (peer)": lambda: _cartpole_vector(1024, 500),
        "VectorEnv B=1024": lambda: _vector(1024, 500),
        "VectorEnv B=1": lambda: _vector(1, 5000),
    }
    us = {}
    for name, make in cases.items():
        try:
            us[name] = timed(make)
        except ImportError as exc:
            print(f"{name:34s} skipped: {exc}")
            continue
        print(f"{name:34s} {us[name][0]:10.1f} us/step wall {us[name][1]:10.1f} us/step CPU")
    pairs = [("single env", "Pendulum-v1 raw (peer)", 1, 1),
             ("PettingZoo N=5", "mpe2 simple_spread N=3 (peer)", 5, 3),
             ("VectorEnv B=1024", "CartPole-v1 vector B=1024 (peer)", 1, 1)]
    for ours, peer, n_ours, n_peer in pairs:
        if ours in us and peer in us:
            ratio = [(n_ours / us[ours][k]) / (n_peer / us[peer][k]) for k in (0, 1)]
            print(f"{ours} / {peer}: {ratio[0]:.2f}x wall, {ratio[1]:.2f}x CPU (agent-steps/s)")
    if with_kernel:
        kernel_breakdown()
    if with_scaling:
        scaling()
    if with_warmup:
        warmup()
    if not no_profile:
        for name in ("single env", "VectorEnv B=1024", "PettingZoo N=5"):
            print(f"\n=== cProfile: {name} (sorted by own time) ===")
            print(profile(cases[name]))
