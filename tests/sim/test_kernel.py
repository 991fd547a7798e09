"""The fused step kernel (through World) against the numpy oracle (tests/sim/oracle.py)."""

import importlib.util
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from vfl_env.sim import kernel, noise
from vfl_env.sim.config import make_config
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.maneuvers import MANEUVERS
from vfl_env.sim.world import World

_spec = importlib.util.spec_from_file_location("vfl_kernel_oracle",
                                               pathlib.Path(__file__).with_name("oracle.py"))
oracle = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = oracle  # its dataclass resolves its annotations in its module
_spec.loader.exec_module(oracle)

TOL = {"rtol": 1e-9, "atol": 1e-9}


def random_config(seed: int, **fixed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    tree = [-1] + [int(rng.integers(-1, i)) for i in range(n - 1)]  # a random parent list
    formation = [str(rng.choice(["chain", "wedge"])), tree][int(rng.integers(0, 2))]
    kw = dict(
        n_followers=n, formation=formation, xi=float(rng.choice([0.0, 0.5, 1.0, rng.uniform(0, 1)])),
        zeta=float(rng.uniform(0.5, 2.0)), delta=float(rng.choice([0.0, 0.2, rng.uniform(-0.3, 0.5)])),
        dt=float(rng.choice([0.02, 0.05, 0.1])), maneuver=str(rng.choice(sorted(MANEUVERS))),
        sensing=str(rng.choice(["pose", "position", "panoramic"])),
        leader_velocity=str(rng.choice(["hidden", "known"])),
        noise_std=float(rng.choice([0.0, 2.0])), dropout=float(rng.choice([0.0, 0.3])),
        max_steps=int(rng.integers(20, 60)), start_spread=(0.8, 0.8, 0.6), r_max=8.0,
    )
    if rng.uniform() < 0.5:
        kw["desired"] = (float(rng.uniform(1.0, 2.0)), float(rng.uniform(-1.0, 1.0)))
    kw.update(fixed)
    return make_config(**kw)


def random_gap(seed: int) -> dict:
    """Reality-gap options drawn at random (each on or off), for :func:`random_config`."""
    rng = np.random.default_rng(1000 + seed)
    on = rng.uniform(size=6) < (0.5, 0.5, 0.6, 0.6, 0.6, 0.6)
    gap = dict(latency_steps=int(rng.integers(1, 4)), latency_jitter=int(rng.integers(1, 4)),
               actuator_tau=tuple(float(x) for x in rng.choice([0.0, 0.05, 0.3], 2)),
               accel_max=tuple(float(x) for x in rng.choice([0.0, 0.5, 4.0], 2)),
               slip_std=tuple(float(x) for x in rng.choice([0.0, 0.05, 0.2], 2)),
               calibration_error=float(rng.choice([0.02, 0.1, 0.3])))
    return {k: v for (k, v), keep in zip(gap.items(), on) if keep}


def _compare(world: World, state: oracle.State) -> None:
    assert np.allclose(world.poses, state.poses, **TOL)
    assert np.allclose(world.raw, state.raw, **TOL)
    assert np.array_equal(world.seen, state.seen)
    assert np.array_equal(world.keys, state.keys)
    assert np.allclose(world.params, state.params, **TOL)
    if state.true is not None:
        assert np.allclose(world.true_camera, state.true, **TOL)


def run_both(c, batch=3, steps=60, seed=0):
    """Step a World and the oracle side by side from the same seeded starts."""
    world = World(c, batch)
    world.seed(range(batch), [seed + i for i in range(batch)])
    world.reset(range(batch))
    ke = noise.hash64(noise.seed_key(seed + np.arange(batch)), 0)  # episode 0 of each stream
    state = oracle.start(c, ke)
    _compare(world, state)
    assert np.allclose(world.obs, oracle.observe(c, state), **TOL)
    assert np.all(world.reason == 0) and np.all(world.reward == 0)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        action = rng.uniform(-1.3, 1.3, (batch, c.n_followers, 2))  # beyond the box: clipped alike
        world.step(action)
        out = oracle.step(c, state, action)
        _compare(world, state)
        assert np.allclose(world.relative_state, out["relative_state"], **TOL)
        assert np.allclose(world.error, out["error"], equal_nan=True, **TOL)
        assert np.allclose(world.reward, out["reward"], **TOL)
        assert np.array_equal(world.reason, out["reason"])
        assert np.array_equal(world.alive, state.alive)
        assert np.allclose(world.obs, out["obs"], rtol=1e-5, atol=1e-5)  # float32
    return world


@pytest.mark.parametrize("seed", range(12))
def test_kernel_matches_the_numpy_oracle_on_random_configs(seed):
    run_both(random_config(seed), seed=seed)


@pytest.mark.parametrize("seed", range(12))
def test_kernel_matches_the_oracle_with_the_reality_gap(seed):
    """Latency with jitter, actuator lag, slew limits, slip and calibration error (each on at random)
    against the oracle's own implementation of their definitions."""
    gap = random_gap(seed)
    assert gap
    run_both(random_config(seed, **gap), seed=seed, steps=50)


@pytest.mark.parametrize("name", sorted(MANEUVERS))
def test_every_maneuver_matches_the_oracle_with_noise_and_dropout(name):
    c = random_config(100, maneuver=name, noise_std=1.5, dropout=0.2, max_steps=400)
    world = run_both(c, steps=80)
    v, w = c.maneuver.velocity(world.time(), world.params)
    assert np.allclose(world.cmd, np.stack([v, w], -1), **TOL)


def test_a_python_maneuver_is_evaluated_outside_the_kernel():
    calls = []

    def fn(t):
        calls.append(t)
        return 1.0, 0.2 * np.sin(t)

    c = random_config(3, maneuver=fn, leader_velocity="known", max_steps=500)
    assert World(c)._kind == kernel.K_PYTHON
    calls.clear()
    run_both(c, batch=2, steps=30)
    assert calls  # the user's function drove the leader


def test_end_reasons_terminations_and_time_limit_follow_the_oracle():
    # a chain with a follower started next to collision: collision, then parent_lost below it
    c = make_config(n_followers=3, formation="chain", max_steps=30)
    world = World(c, 1)
    world.seed([0], [0])
    rel = np.array([(1.5, 1.0, 0.0), (0.55, 0.0, 0.0), (1.5, 1.0, 0.0)])
    world.reset([0], relative_state=rel)
    state = oracle.start(c, noise.hash64(noise.seed_key(np.array([0])), 0), rel)
    action = np.tile([0.5, 0.0], (1, 3, 1))
    action[0, 1] = (1.0, 0.0)
    seen = set()
    for _ in range(30):
        world.step(action)
        out = oracle.step(c, state, action)
        assert np.array_equal(world.reason, out["reason"])
        seen.update(int(r) for r in world.reason.ravel())
    assert {EndReason.COLLISION, EndReason.PARENT_LOST, EndReason.TIME_LIMIT} <= seen
    assert np.array_equal(world.terminated, (world.reason > 0) & (world.reason < 4))


def test_relative_state_and_leader_pose_options_give_exact_starts():
    c = random_config(5, n_followers=3, formation="wedge", desired=(1.5, 0.5))
    world = World(c, 2)
    world.seed([0, 1], [0, 1])
    world.reset([0, 1], relative_state=(1.2, 0.3, 0.1), leader_pose=(2.0, -1.0, 0.5))
    assert np.allclose(world.relative_state, (1.2, 0.3, 0.1))
    assert np.allclose(world.poses[:, 0], (2.0, -1.0, 0.5))
    with pytest.raises(ValueError, match="relative_state"):
        world.reset([0], relative_state=(0.1, 0.0, 0.0))  # inside r_min


def test_a_nan_action_raises_and_changes_nothing():
    world = World(make_config(), 2)
    world.seed([0, 1], [0, 1])
    world.reset([0, 1])
    before = world.poses.copy()
    with pytest.raises(ValueError, match="finite"):
        world.step(np.array([[[0.0, 0.0]], [[np.nan, 0.0]]]))
    assert np.array_equal(world.poses, before) and np.all(world.steps == 0)


def _compiled(name):
    """A kernel helper as the compiled kernel runs it (helpers have no CPython wrapper of their own)."""
    fn = getattr(kernel, name)
    if not hasattr(fn, "py_func"):
        return fn  # the JIT is off: the plain function
    import numba

    return numba.njit(error_model="numpy")(fn.py_func)  # the same source, compiled with a wrapper


def test_arc_is_exact_and_finite_as_w_goes_to_zero():
    from vfl_env.sim.kinematics import unicycle_step

    arc = _compiled("arc")
    for w in (0.0, 1e-12, 1e-6, 0.3, -2.0, 50.0):
        for exact in (False, True):
            poses = np.array([[[0.3, -0.2, 3.1]]])
            heading = np.array([[[np.cos(3.1), np.sin(3.1)]]])
            arc(poses, heading, 0, 0, 1.2, w, 0.05, exact)
            assert np.allclose(poses[0, 0], unicycle_step(np.array([0.3, -0.2, 3.1]), 1.2, w, 0.05), rtol=0,
                               atol=1e-14)
            assert np.allclose(heading[0, 0], (np.cos(poses[0, 0, 2]), np.sin(poses[0, 0, 2])), rtol=0,
                               atol=1e-15)


def test_rotated_headings_stay_on_the_exact_ones_over_a_long_episode():
    """The kernel rotates each heading's (cos, sin) by the arc's angle and recomputes it with libm
    every RESYNC steps: the rounding of the rotations stays at a few ulp."""
    world = World(make_config(maneuver="random", max_steps=10**6), 4)
    world.seed(range(4), range(4))
    world.reset(range(4))
    rng = np.random.default_rng(0)
    worst = 0.0
    for t in range(3 * kernel.RESYNC + 5):
        world.step(rng.uniform(-1, 1, (4, 1, 2)))
        th = world.poses[..., 2]
        err = np.abs(world.heading - np.stack([np.cos(th), np.sin(th)], -1)).max()
        worst = max(worst, err)
        if world.steps[0] % kernel.RESYNC == 0:
            assert err <= 4e-16, (t, err)  # recomputed exactly (libm, up to its own last bit)
    assert worst < 1e-14


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # plain Python: wraps on purpose
def test_scalar_hash_equals_the_vectorised_one():
    hash64, uniform53 = _compiled("hash64"), _compiled("uniform53")
    uniform_pair, normal_pair = _compiled("uniform_pair"), _compiled("normal_pair")
    keys = noise.seed_key(np.arange(5))
    for key in keys:
        for counter in (0, 1, 7, 2**40 + 3):
            h = np.uint64(hash64(key, counter))
            assert int(h) == int(noise.hash64(key, counter))
            assert uniform53(h) == float(noise.uniform(key, counter))
            assert np.allclose(uniform_pair(h), noise.uniform_pair(key, counter), rtol=0, atol=0)
            assert np.allclose(normal_pair(h), noise.normal_pair(key, counter), rtol=1e-14, atol=1e-14)


_SCRIPT = """
import json, sys, numpy as np
from vfl_env.sim.config import make_config
from vfl_env.sim.jit import ENABLED
from vfl_env.sim.world import World
c = make_config(n_followers=3, formation="wedge", maneuver="random", noise_std=1.0, dropout=0.2,
                sensing="pose", leader_velocity="known", **json.loads(sys.argv[1]))
w = World(c, 2)
w.seed([0, 1], [4, 5])
w.reset([0, 1])
rng = np.random.default_rng(0)
obs, applied = [w.obs.tolist()], []
for _ in range(40):
    w.step(rng.uniform(-1, 1, (2, 3, 2)))
    obs.append(w.obs.tolist())
    applied.append(w.applied.tolist())
print(json.dumps({"jit": ENABLED, "obs": obs, "reason": w.reason.tolist(), "applied": applied,
                  "camera": w.true_camera.tolist()}))
"""


def _run(jit: str, **config) -> dict:
    env = {**os.environ, "VFL_ENV_JIT": jit, "PYTHONPATH": os.getcwd()}
    out = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(config)], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("config", [{}, {"latency_steps": 2, "latency_jitter": 2, "actuator_tau": [0.2, 0.05],
                                         "accel_max": [2.0, 5.0], "slip_std": [0.1, 0.1],
                                         "calibration_error": 0.2}], ids=["nominal", "reality-gap"])
def test_plain_python_kernel_gives_the_compiled_results(config):
    plain, compiled = _run("0", **config), _run("1", **config)
    assert plain["jit"] is False
    assert np.allclose(plain["obs"], compiled["obs"], rtol=1e-5, atol=1e-5)
    assert np.allclose(plain["applied"], compiled["applied"], rtol=1e-9, atol=1e-12)
    assert np.allclose(plain["camera"], compiled["camera"], rtol=1e-12, atol=0)
    assert plain["reason"] == compiled["reason"]


def test_the_kernels_signatures_follow_its_state_and_model_order():
    """step, step_gap, reset and observe take kernel.STATE then kernel.MODEL first (World passes its
    one tuple of them with *), and World holds every one of them."""
    import inspect

    first = list(kernel.STATE + kernel.MODEL)
    for name in ("step", "step_gap", "reset", "observe", "_step"):
        fn = getattr(kernel, name)
        params = list(inspect.signature(getattr(fn, "py_func", fn)).parameters)
        assert params[:len(first)] == first, name
    world = World(make_config(), 1)
    assert all(world._args[j] is getattr(world, k) for j, k in enumerate(kernel.STATE))


_THREADS_SCRIPT = """
import hashlib, json, sys, numpy as np, vfl_env
from vfl_env.sim import jit
env = vfl_env.FormationVectorEnv(num_envs=64, n_followers=4, formation=(-1, 0, 0, 1), maneuver="random",
                                 noise_std=1.0, dropout=0.1, max_steps=40, **json.loads(sys.argv[1]))
obs, _ = env.reset(seed=3)
h = hashlib.sha256(obs.tobytes())
rng = np.random.default_rng(0)
for _ in range(120):
    obs, r, term, trunc, info = env.step(rng.uniform(-1.2, 1.2, (64, 4, 2)))
    for x in (obs, r, term, trunc, info["follower_velocity"], env.world.poses, env.world.truth,
              env.world.gap):
        h.update(np.ascontiguousarray(x).tobytes())
bad = np.zeros((64, 4, 2))
bad[63, 3, 1] = np.nan
before = env.world.poses.copy()
try:
    env.step(bad)
except ValueError:
    pass
print(json.dumps({"threads": jit.THREADS, "step": env.world.step_kernel.__name__, "hash": h.hexdigest(),
                  "unchanged": bool(np.array_equal(before, env.world.poses))}))
"""


def _threads_run(threads: int, **config) -> dict:
    env = {**os.environ, "VFL_ENV_THREADS": str(threads), "PYTHONPATH": os.getcwd()}
    out = subprocess.run([sys.executable, "-c", _THREADS_SCRIPT, json.dumps(config)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("config", [{}, {"latency_steps": 2, "latency_jitter": 1, "actuator_tau": 0.1,
                                         "accel_max": 3.0, "slip_std": 0.1, "calibration_error": 0.1}],
                         ids=["nominal", "reality-gap"])
def test_two_threads_give_one_threads_results_bit_for_bit(config):
    """VFL_ENV_THREADS=2 runs the parallel variant of the step kernel (envs split over threads): the
    same bytes as one thread over 120 steps with autoresets, and a NaN action still changes nothing."""
    import numba

    from vfl_env.sim.jit import ENABLED

    if not ENABLED or numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs the JIT and 2 cores")
    one, two = _threads_run(1, **config), _threads_run(2, **config)
    assert (one["threads"], two["threads"]) == (1, 2)
    assert two["step"].endswith("_threads") and not one["step"].endswith("_threads")
    assert one["hash"] == two["hash"]
    assert one["unchanged"] and two["unchanged"]


@pytest.mark.parametrize("gap", [{}, {"latency_steps": 2, "actuator_tau": (0.1, 0.1)}])
def test_a_pickled_world_steps_its_own_arrays_exactly_as_the_original(gap):
    """The kernel's argument tuple and the reward view are rebuilt on unpickling: the copy steps
    (and its read-outs follow) its own arrays, bit for bit the original's (a checkpoint restores
    one; before, the copy stepped arrays it no longer read)."""
    import pickle

    c = make_config(n_followers=2, maneuver="weave", noise_std=1.0, **gap)
    world = World(c, 3)
    world.seed(range(3), [5, 6, 7])
    world.reset(range(3))
    rng = np.random.default_rng(0)
    for _ in range(10):
        world.step(rng.uniform(-1, 1, (3, 2, 2)))
    copy = pickle.loads(pickle.dumps(world))
    for _ in range(20):
        action = rng.uniform(-1, 1, (3, 2, 2))
        world.step(action)
        copy.step(action)
        assert np.array_equal(copy.obs, world.obs) and np.array_equal(copy.reward, world.reward)
        assert np.array_equal(copy.poses, world.poses) and np.array_equal(copy.steps, world.steps)
    assert np.shares_memory(copy.reward, copy.truth) and not np.shares_memory(copy.obs, world.obs)
