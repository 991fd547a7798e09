"""The catalogue of bad inputs (docs/bad-inputs.md): each entry raises (or warns) as documented, with
a message that names the argument and its value.

``python tests/envs/test_bad_inputs.py > docs/bad-inputs.md`` writes the docs table from this
catalogue by running every entry.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

import vfl_env
from vfl_env import FollowTheLeaderEnv, FollowTheLeaderVectorEnv, FormationVectorEnv, formation_v1
from vfl_env.sim import make_config
from vfl_env.sim.validate import MAX_AGENTS, ResetNeeded

ID = "vfl_env/FollowTheLeader-v1"


@dataclass(frozen=True)
class Bad:
    id: str
    what: str
    call: Callable[[], object]
    error: type
    needles: tuple[str, ...]  # what the message must contain: the argument and its value
    warns: bool = False  # a warning (PettingZoo's documented behaviour), not an error


# ---------------------------------------------------------------- builders
def _single(**kw):
    env = FollowTheLeaderEnv(**kw)
    env.reset(seed=0)
    return env


def _ended(truncate: bool, make=FollowTheLeaderEnv):
    env = make(max_steps=3) if truncate else make()
    env.reset(seed=0)
    for _ in range(1000):
        _, _, term, trunc, _ = env.step(np.zeros(2) if truncate else np.array([1.0, 1.0]))
        if term or trunc:
            return env
    raise AssertionError("the episode did not end")


def _parallel(**kw):
    env = formation_v1.parallel_env(**kw)
    env.reset(seed=0)
    return env


def _parallel_done():
    env = _parallel(max_cycles=2)
    while env.agents:
        env.step({a: np.zeros(2) for a in env.agents})
    return env


def _vector(n=2, **kw):
    env = FollowTheLeaderVectorEnv(num_envs=n, **kw)
    env.reset(seed=0)
    return env


def _formvec(n=2, **kw):
    env = FormationVectorEnv(num_envs=n, **kw)
    env.reset(seed=0)
    return env


def _aec_first_step(action):
    """The AEC env's first agent (follower_0) steps with ``action``; the error must come now."""
    env = formation_v1.env(n_followers=2)
    env.reset(seed=0)
    assert env.agent_selection == "follower_0"
    env.step(action)
    return env


def _make_vec(n, **kw):
    return gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def _aec_before_reset():
    formation_v1.env().step(np.zeros(2))


def _set_max_cycles_then_step():
    env = _parallel()
    env.max_cycles = 0
    env.step({a: np.zeros(2) for a in env.agents})


def _set_formvec_max_cycles_then_step():
    env = _formvec()
    env.max_cycles = -1
    env.step(np.zeros((2, 3, 2)))


def _bad_env_var():
    import os

    old = os.environ.get("VFL_ENV_MAX_AGENTS")
    os.environ["VFL_ENV_MAX_AGENTS"] = "lots"
    try:
        make_config(n_followers=2)
    finally:
        if old is None:
            del os.environ["VFL_ENV_MAX_AGENTS"]
        else:
            os.environ["VFL_ENV_MAX_AGENTS"] = old


def _bad_threads_var(value: str):
    import os

    from vfl_env.sim.jit import threads_from_env

    old = os.environ.get("VFL_ENV_THREADS")
    os.environ["VFL_ENV_THREADS"] = value
    try:
        threads_from_env()
    finally:
        if old is None:
            del os.environ["VFL_ENV_THREADS"]
        else:
            os.environ["VFL_ENV_THREADS"] = old


def _late_nan(t):
    """A user's leader whose (v, w) goes NaN from t = 0.5 s."""
    return (float("nan"), 0.0) if t >= 0.5 else (1.0, 0.0)


def _step_into_late_nan(kind: str):
    """Step an env kind with a good enough action until the leader's maneuver goes NaN."""
    if kind == "single":
        env = FollowTheLeaderEnv(maneuver=_late_nan)
        env.reset(seed=0)
        step = lambda: env.step(np.array([0.5, 0.0]))  # noqa: E731
    elif kind == "vector":
        env = _vector(maneuver=_late_nan)
        step = lambda: env.step(np.full((2, 2), [0.5, 0.0]))  # noqa: E731
    else:
        env = _parallel(maneuver=_late_nan)
        step = lambda: env.step({a: np.array([0.5, 0.0]) for a in env.agents})  # noqa: E731
    for _ in range(20):
        step()


Z2 = np.zeros(2)
BIG = 10**7

CATALOGUE: list[Bad] = [
    # --- step order
    Bad("single-step-before-reset", "`FollowTheLeaderEnv().step(a)` before any reset",
        lambda: FollowTheLeaderEnv().step(Z2), ResetNeeded, ("step()", "before reset()")),
    Bad("make-step-before-reset", "`gym.make(id).step(a)` before any reset (Gymnasium's OrderEnforcing)",
        lambda: gym.make(ID).step(Z2), gym.error.ResetNeeded, ("step()", "reset()")),
    Bad("vector-step-before-reset", "`FollowTheLeaderVectorEnv(num_envs=2).step(a)` before any reset",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).step(np.zeros((2, 2))), ResetNeeded,
        ("step()", "before reset()", "[0, 1]")),
    Bad("make-vec-step-before-reset", "`gym.make_vec(id, 2, vector_entry_point).step(a)` before any reset",
        lambda: _make_vec(2).step(np.zeros((2, 2))), ResetNeeded, ("step()", "before reset()")),
    Bad("formvec-step-before-reset", "`FormationVectorEnv(num_envs=2).step(a)` before any reset",
        lambda: FormationVectorEnv(num_envs=2).step(np.zeros((2, 3, 2))), ResetNeeded,
        ("step()", "before reset()")),
    Bad("parallel-step-before-reset", "`formation_v1.parallel_env().step({})` before any reset",
        lambda: formation_v1.parallel_env().step({}), ResetNeeded, ("step()", "before reset()")),
    Bad("aec-step-before-reset", "`formation_v1.env().step(a)` before any reset (PettingZoo's wrapper)",
        _aec_before_reset, AssertionError, ("reset()", "before step")),
    Bad("single-step-after-termination", "single env stepped after `terminated=True`",
        lambda: _ended(False).step(Z2), ResetNeeded, ("after the episode ended", "end_reason=")),
    Bad("single-step-after-truncation", "single env stepped after `truncated=True`",
        lambda: _ended(True).step(Z2), ResetNeeded, ("after the episode ended", "TIME_LIMIT")),
    Bad("make-step-after-truncation", "`gym.make` env stepped after `truncated=True`",
        lambda: _ended(True, lambda **kw: gym.make(ID, **kw)).step(Z2), ResetNeeded,
        ("after the episode ended", "TIME_LIMIT")),
    Bad("parallel-step-no-live-agents", "parallel env stepped with no live agents (warns as PettingZoo's "
        "AEC wrapper does; returns empty dicts, nothing moves)",
        lambda: _parallel_done().step({}), UserWarning, ("step()", "terminated or truncated"), warns=True),
    # --- actions
    Bad("single-complex-action", "single env action `[0.5+1j, 0.1]`",
        lambda: _single().step(np.array([0.5 + 1j, 0.1])), ValueError, ("action", "0.5+1.j", "real")),
    Bad("vector-complex-action", "vector env actions of complex dtype",
        lambda: _vector().step(np.full((2, 2), 0.5 + 1j)), ValueError, ("actions", "0.5+1.j", "real")),
    Bad("formvec-complex-action", "formation vector env actions of complex dtype",
        lambda: _formvec().step(np.full((2, 3, 2), 0.5j)), ValueError, ("actions", "0.+0.5j", "real")),
    Bad("parallel-complex-action", "parallel env action `{agent: [1j, 0]}`",
        lambda: _parallel(n_followers=1).step({"follower_0": [1j, 0.0]}), ValueError,
        ("actions['follower_0']", "1j", "real")),
    Bad("parallel-array-actions", "parallel env `step(np.zeros((3, 2)))` (an array, not a dict)",
        lambda: _parallel().step(np.zeros((3, 2))), ValueError, ("actions must be a dict", "ndarray")),
    Bad("parallel-list-actions", "parallel env `step([[0, 0]] * 3)` (a list, not a dict)",
        lambda: _parallel().step([[0, 0]] * 3), ValueError, ("actions must be a dict", "list")),
    # --- reset options
    Bad("options-str", "`reset(options=\"abc\")`",
        lambda: FollowTheLeaderEnv().reset(options="abc"), ValueError, ("options", "'abc'", "dict")),
    Bad("options-list", "vector `reset(options=[1, 2])`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).reset(options=[1, 2]), ValueError,
        ("options", "[1, 2]", "dict")),
    Bad("options-int", "parallel `reset(options=3)`",
        lambda: formation_v1.parallel_env().reset(options=3), ValueError, ("options", "3", "dict")),
    Bad("options-int-formvec", "formation vector `reset(options=3)`",
        lambda: FormationVectorEnv(num_envs=2).reset(options=3), ValueError, ("options", "3", "dict")),
    Bad("relative-state-str", "`reset(options={\"relative_state\": \"abc\"})`",
        lambda: FollowTheLeaderEnv().reset(options={"relative_state": "abc"}), ValueError,
        ("options['relative_state']", "'abc'", "(x1, x2, x3)")),
    Bad("relative-state-complex", "`relative_state=(1.5+1j, 1, 0)`",
        lambda: FollowTheLeaderEnv().reset(options={"relative_state": (1.5 + 1j, 1.0, 0.0)}), ValueError,
        ("options['relative_state']", "1.5+1j")),
    Bad("relative-state-nan", "`relative_state=(nan, 1, 0)`",
        lambda: FollowTheLeaderEnv().reset(options={"relative_state": (np.nan, 1.0, 0.0)}), ValueError,
        ("options['relative_state']", "nan", "finite")),
    Bad("leader-pose-huge", "`leader_pose=(1e300, 0, 0)`",
        lambda: FollowTheLeaderEnv().reset(options={"leader_pose": (1e300, 0.0, 0.0)}), ValueError,
        ("options['leader_pose']", "1e+300", "1e+06")),
    Bad("leader-pose-huge-heading", "`leader_pose=(0, 0, 1e300)` on the parallel env",
        lambda: formation_v1.parallel_env().reset(options={"leader_pose": (0.0, 0.0, 1e300)}), ValueError,
        ("options['leader_pose']", "1e+300", "1e+06")),
    Bad("leader-pose-str", "formation vector `leader_pose=\"abc\"`",
        lambda: FormationVectorEnv(num_envs=2).reset(options={"leader_pose": "abc"}), ValueError,
        ("options['leader_pose']", "'abc'", "(x, y, theta)")),
    Bad("leader-pose-shape", "`leader_pose=(1, 2)`",
        lambda: FollowTheLeaderEnv().reset(options={"leader_pose": (1.0, 2.0)}), ValueError,
        ("options['leader_pose']", "(1.0, 2.0)", "shape")),
    Bad("params-shape", "`maneuver=\"random\"`, `reset(options={\"params\": (1, 2)})`",
        lambda: FollowTheLeaderEnv(maneuver="random").reset(options={"params": (1.0, 2.0)}), ValueError,
        ("options['params']", "shape (2,)", "(19,)")),
    Bad("params-nan", "`params` with a NaN, vector env",
        lambda: _vector(maneuver="random").reset(options={"params": np.r_[np.nan, np.ones(18)]}), ValueError,
        ("options['params']", "nan", "finite")),
    Bad("params-str", "parallel `reset(options={\"params\": \"abc\"})`",
        lambda: _parallel(maneuver="random").reset(options={"params": "abc"}), ValueError,
        ("options['params']", "'abc'", "finite")),
    Bad("params-rows", "formation vector: 3 rows of `params` for 2 copies",
        lambda: _formvec(maneuver="random").reset(options={"params": np.ones((3, 19))}), ValueError,
        ("options['params']", "shape (3, 19)", "(2, 19)")),
    Bad("params-none-taken", "`params=(1,)` for `paper` (no parameters)",
        lambda: FollowTheLeaderEnv().reset(options={"params": (1.0,)}), ValueError,
        ("options['params']", "shape (1,)", "takes none")),
    # --- seeds
    Bad("single-seed-float", "single `reset(seed=1.5)`",
        lambda: FollowTheLeaderEnv().reset(seed=1.5), ValueError, ("seed", "1.5", ">= 0")),
    Bad("vector-seed-float", "vector `reset(seed=1.5)`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).reset(seed=1.5), ValueError, ("seed", "1.5", ">= 0")),
    Bad("formvec-seed-float", "formation vector `reset(seed=1.5)`",
        lambda: FormationVectorEnv(num_envs=2).reset(seed=1.5), ValueError, ("seed", "1.5", ">= 0")),
    Bad("parallel-seed-float", "parallel `reset(seed=1.5)`",
        lambda: formation_v1.parallel_env().reset(seed=1.5), ValueError, ("seed", "1.5", ">= 0")),
    Bad("single-seed-negative", "single `reset(seed=-1)` (Gymnasium refuses it too)",
        lambda: FollowTheLeaderEnv().reset(seed=-1), ValueError, ("seed", "-1", ">= 0")),
    Bad("vector-seed-negative", "vector `reset(seed=-1)`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).reset(seed=-1), ValueError, ("seed", "-1", ">= 0")),
    Bad("parallel-seed-negative", "parallel `reset(seed=-3)`",
        lambda: formation_v1.parallel_env().reset(seed=-3), ValueError, ("seed", "-3", ">= 0")),
    Bad("vector-seed-bool", "vector `reset(seed=True)`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).reset(seed=True), ValueError, ("seed", "True")),
    Bad("vector-seed-list-entry", "vector `reset(seed=[0, 1.5])`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).reset(seed=[0, 1.5]), ValueError, ("seed[1]", "1.5")),
    Bad("vector-seed-list-length", "vector (2 envs) `reset(seed=[0, 1, 2])`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2).reset(seed=[0, 1, 2]), ValueError,
        ("seed list", "num_envs=2", "[0, 1, 2]")),
    Bad("formvec-seed-str", "formation vector `reset(seed=\"7\")`",
        lambda: FormationVectorEnv(num_envs=2).reset(seed="7"), ValueError, ("seed", "'7'")),
    # --- episode length
    Bad("max-cycles-zero", "`parallel_env(max_cycles=0)`",
        lambda: formation_v1.parallel_env(max_cycles=0), ValueError, ("max_cycles", "0", ">= 1")),
    Bad("max-cycles-negative", "`parallel_env(max_cycles=-5)`",
        lambda: formation_v1.parallel_env(max_cycles=-5), ValueError, ("max_cycles", "-5", ">= 1")),
    Bad("max-cycles-str", "`parallel_env(max_cycles=\"abc\")`",
        lambda: formation_v1.parallel_env(max_cycles="abc"), ValueError, ("max_cycles", "'abc'", ">= 1")),
    Bad("max-cycles-float", "`parallel_env(max_cycles=2.5)`",
        lambda: formation_v1.parallel_env(max_cycles=2.5), ValueError, ("max_cycles", "2.5", "integer")),
    Bad("max-cycles-set-zero", "`env.max_cycles = 0` after construction, then `step`",
        _set_max_cycles_then_step, ValueError, ("max_cycles", "0", ">= 1")),
    Bad("formvec-max-cycles-zero", "`FormationVectorEnv(max_cycles=0)`",
        lambda: FormationVectorEnv(num_envs=2, max_cycles=0), ValueError, ("max_cycles", "0", ">= 1")),
    Bad("formvec-max-cycles-set-negative", "formation vector `env.max_cycles = -1`, then `step`",
        _set_formvec_max_cycles_then_step, ValueError, ("max_cycles", "-1", ">= 1")),
    # --- sizes (refused before anything is allocated)
    Bad("n-followers-huge", "`parallel_env(n_followers=10**7)`",
        lambda: formation_v1.parallel_env(n_followers=BIG), ValueError,
        ("n_followers=10000000", str(MAX_AGENTS), "VFL_ENV_MAX_AGENTS")),
    Bad("config-n-followers-huge", "`make_config(n_followers=10**7)`",
        lambda: make_config(n_followers=BIG), ValueError, ("n_followers=10000000", "VFL_ENV_MAX_AGENTS")),
    Bad("num-envs-huge", "`FollowTheLeaderVectorEnv(num_envs=10**7)`",
        lambda: FollowTheLeaderVectorEnv(num_envs=BIG), ValueError,
        ("num_envs=10000000", str(MAX_AGENTS), "VFL_ENV_MAX_AGENTS")),
    Bad("make-vec-num-envs-huge", "`gym.make_vec(id, num_envs=10**7, vector_entry_point)`",
        lambda: _make_vec(BIG), ValueError, ("num_envs=10000000", "VFL_ENV_MAX_AGENTS")),
    Bad("formvec-batch-huge", "`FormationVectorEnv(num_envs=10**5, n_followers=100)`",
        lambda: FormationVectorEnv(num_envs=10**5, n_followers=100, desired=(1.5, 1.0)), ValueError,
        ("num_envs=100000 x n_followers=100", "VFL_ENV_MAX_AGENTS")),
    Bad("max-agents-env-var", "environment variable `VFL_ENV_MAX_AGENTS=lots`",
        _bad_env_var, ValueError, ("VFL_ENV_MAX_AGENTS", "'lots'", ">= 1")),
    # --- the reality gap (refused when the config is built, in every env kind)
    Bad("latency-negative", "`FollowTheLeaderEnv(latency_steps=-1)`",
        lambda: FollowTheLeaderEnv(latency_steps=-1), ValueError, ("latency_steps", "-1", "integer >= 0")),
    Bad("latency-float", "`gym.make(id, latency_steps=1.5)`",
        lambda: gym.make(ID, latency_steps=1.5), ValueError, ("latency_steps", "1.5", "integer >= 0")),
    Bad("latency-bool", "`FollowTheLeaderVectorEnv(num_envs=2, latency_steps=True)`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2, latency_steps=True), ValueError,
        ("latency_steps", "True", "integer >= 0")),
    Bad("latency-str", "`parallel_env(latency_steps=\"2\")`",
        lambda: formation_v1.parallel_env(latency_steps="2"), ValueError,
        ("latency_steps", "'2'", "integer")),
    Bad("latency-huge", "`make_config(latency_steps=10**6)` (a ring buffer of that many frames per follower)",
        lambda: make_config(latency_steps=10**6), ValueError, ("latency_steps", "1000000", "<= 1000")),
    Bad("jitter-negative", "`FormationVectorEnv(num_envs=2, latency_jitter=-2)`",
        lambda: FormationVectorEnv(num_envs=2, latency_jitter=-2), ValueError,
        ("latency_jitter", "-2", "integer >= 0")),
    Bad("jitter-float", "`make_config(latency_jitter=0.5)`",
        lambda: make_config(latency_jitter=0.5), ValueError, ("latency_jitter", "0.5", "integer >= 0")),
    Bad("actuator-tau-negative", "`FollowTheLeaderEnv(actuator_tau=(-0.1, 0.0))`",
        lambda: FollowTheLeaderEnv(actuator_tau=(-0.1, 0.0)), ValueError,
        ("actuator_tau", "(-0.1, 0.0)", ">= 0")),
    Bad("actuator-tau-nan", "`parallel_env(actuator_tau=(nan, 0.1))`",
        lambda: formation_v1.parallel_env(actuator_tau=(float("nan"), 0.1)), ValueError,
        ("actuator_tau", "nan", "finite")),
    Bad("actuator-tau-length", "`make_config(actuator_tau=(0.1, 0.2, 0.3))`",
        lambda: make_config(actuator_tau=(0.1, 0.2, 0.3)), ValueError,
        ("actuator_tau", "(0.1, 0.2, 0.3)", "pair (v, w)")),
    Bad("actuator-tau-str", "`make_config(actuator_tau=\"fast\")`",
        lambda: make_config(actuator_tau="fast"), ValueError, ("actuator_tau", "'fast'", "pair (v, w)")),
    Bad("accel-max-negative", "`FormationVectorEnv(num_envs=2, accel_max=-1.0)`",
        lambda: FormationVectorEnv(num_envs=2, accel_max=-1.0), ValueError, ("accel_max", "-1.0", ">= 0")),
    Bad("accel-max-inf", "`make_config(accel_max=(inf, 1.0))`",
        lambda: make_config(accel_max=(float("inf"), 1.0)), ValueError, ("accel_max", "inf", "finite")),
    Bad("slip-std-negative", "`FollowTheLeaderVectorEnv(num_envs=2, slip_std=(0.1, -0.1))`",
        lambda: FollowTheLeaderVectorEnv(num_envs=2, slip_std=(0.1, -0.1)), ValueError,
        ("slip_std", "(0.1, -0.1)", ">= 0")),
    Bad("slip-std-nan", "`make_config(slip_std=nan)`",
        lambda: make_config(slip_std=float("nan")), ValueError, ("slip_std", "nan", "finite")),
    Bad("slip-std-length", "`make_config(slip_std=[0.1])`",
        lambda: make_config(slip_std=[0.1]), ValueError, ("slip_std", "[0.1]", "pair (v, w)")),
    Bad("slip-std-complex", "`make_config(slip_std=(0.1j, 0))`",
        lambda: make_config(slip_std=(0.1j, 0)), ValueError, ("slip_std", "0.1j", "finite numbers")),
    Bad("calibration-error-one", "`FollowTheLeaderEnv(calibration_error=1.0)`",
        lambda: FollowTheLeaderEnv(calibration_error=1.0), ValueError,
        ("calibration_error", "1.0", "[0, 1)")),
    Bad("calibration-error-negative", "`parallel_env(calibration_error=-0.1)`",
        lambda: formation_v1.parallel_env(calibration_error=-0.1), ValueError,
        ("calibration_error", "-0.1", "[0, 1)")),
    Bad("calibration-error-nan", "`FormationVectorEnv(num_envs=2, calibration_error=nan)`",
        lambda: FormationVectorEnv(num_envs=2, calibration_error=float("nan")), ValueError,
        ("calibration_error", "nan", "[0, 1)")),
    Bad("calibration-error-bool", "`make_config(calibration_error=True)`",
        lambda: make_config(calibration_error=True), ValueError, ("calibration_error", "True", "[0, 1)")),
    Bad("threads-env-var", "environment variable `VFL_ENV_THREADS=lots` (read when `vfl_env` is imported)",
        lambda: _bad_threads_var("lots"), ValueError, ("VFL_ENV_THREADS", "'lots'", "integer in 1..")),
    Bad("threads-env-var-zero", "environment variable `VFL_ENV_THREADS=0`",
        lambda: _bad_threads_var("0"), ValueError, ("VFL_ENV_THREADS", "'0'", "NUMBA_NUM_THREADS")),
    # --- a user's maneuver that goes non-finite mid-episode: its error, not an actions error
    *[Bad(f"{kind}-maneuver-nan-mid-episode", f"a maneuver callable that returns NaN from t = 0.5 s ({kind})",
          lambda kind=kind: _step_into_late_nan(kind), ValueError,
          ("maneuver callable '_late_nan'", "non-finite (v, w)", "t=0.5 s"))
      for kind in ("single", "vector", "parallel")],
    # --- physically implausible settings (vfl_env.sim.config.MAX_DT, MAX_NOISE_STD)
    Bad("dt-huge", "`FollowTheLeaderEnv(dt=1e9)` (past MAX_DT = 1 s)",
        lambda: FollowTheLeaderEnv(dt=1e9), ValueError, ("dt", "1000000000.0", "MAX_DT = 1 s")),
    Bad("formvec-dt-past-bound", "`FormationVectorEnv(num_envs=2, dt=1.5)`",
        lambda: FormationVectorEnv(num_envs=2, dt=1.5), ValueError, ("dt", "1.5", "at most")),
    Bad("noise-std-huge", "`parallel_env(noise_std=1e12)` (past MAX_NOISE_STD = 1000 px)",
        lambda: formation_v1.parallel_env(noise_std=1e12), ValueError,
        ("noise_std", "1000000000000.0", "MAX_NOISE_STD = 1000 px")),
    Bad("make-noise-std-past-bound", "`gym.make(id, noise_std=1001)`",
        lambda: gym.make(ID, noise_std=1001), ValueError, ("noise_std", "1001", "at most")),
    # --- actions that are not real numbers (numpy would read True as 1.0 and "0.5" as 0.5)
    Bad("single-str-action", "single env action `[\"0.5\", 0.1]`",
        lambda: _single().step(["0.5", 0.1]), ValueError, ("action", "'0.5'", "not bools or strings")),
    Bad("single-bool-action", "single env action `[True, 0.0]`",
        lambda: _single().step([True, 0.0]), ValueError, ("action", "True", "not bools or strings")),
    Bad("single-bool-array-action", "single env action `np.array([True, False])`",
        lambda: _single().step(np.array([True, False])), ValueError, ("action", "True", "not bools")),
    Bad("vector-str-actions", "vector env actions `np.array([[\"1\", \"0\"]] * 2)`",
        lambda: _vector().step(np.array([["1", "0"]] * 2)), ValueError, ("actions", "'1'", "strings")),
    Bad("formvec-bool-actions", "formation vector env actions of bool dtype",
        lambda: _formvec().step(np.ones((2, 3, 2), dtype=bool)), ValueError, ("actions", "True", "bools")),
    Bad("parallel-str-action", "parallel env `{agent: \"ab\"}`",
        lambda: _parallel().step({a: "ab" for a in formation_v1.parallel_env().possible_agents}), ValueError,
        ("actions['follower_0']", "'ab'", "strings")),
    Bad("parallel-bool-action", "parallel env `{agent: [True, False]}`",
        lambda: _parallel().step({a: [True, False] for a in formation_v1.parallel_env().possible_agents}),
        ValueError, ("actions['follower_0']", "True", "bools")),
    Bad("aec-nan-action-at-its-agent", "AEC env: follower_0 steps with `[nan, 0]` (refused at follower_0's "
        "step, not at the last agent's)",
        lambda: _aec_first_step(np.array([np.nan, 0.0])), ValueError, ("'follower_0'", "nan", "finite")),
    Bad("aec-str-action", "AEC env: follower_0 steps with `\"go\"`",
        lambda: _aec_first_step("go"), ValueError, ("'follower_0'", "'go'", "strings")),
]


def _outcome(bad: Bad) -> tuple[type | None, str]:
    """Run an entry: the type and message of what it raised (or warned)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            bad.call()
        except Exception as exc:  # noqa: BLE001 - the catalogue records whatever comes out
            return type(exc), str(exc)
    hits = [w for w in caught if issubclass(w.category, bad.error)]
    return (hits[0].category, str(hits[0].message)) if hits else (None, "")


@pytest.mark.parametrize("bad", CATALOGUE, ids=[b.id for b in CATALOGUE])
def test_bad_input(bad: Bad):
    if bad.warns:
        with pytest.warns(bad.error) as record:
            out = bad.call()
        assert out == ({}, {}, {}, {}, {})
        message = str(record[0].message)
    else:
        with pytest.raises(bad.error) as info:
            bad.call()
        message = str(info.value)
    for needle in bad.needles:
        assert needle in message, f"{needle!r} not in {message!r}"


def test_catalogue_ids_unique():
    assert len({b.id for b in CATALOGUE}) == len(CATALOGUE)


def test_docs_list_every_entry():
    """docs/bad-inputs.md is generated from this catalogue and states its count."""
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "bad-inputs.md").read_text()
    assert f"{len(CATALOGUE)} bad inputs" in text
    for b in CATALOGUE:
        assert f"`{b.id}`" in text


# ----------------------------------------------------- accepted neighbours of the bad inputs
def test_numpy_integer_seeds_equal_python_ints():
    """np.int64 seeds are accepted by the single, vector and parallel env alike, as the same int."""
    single = [FollowTheLeaderEnv().reset(seed=s)[0] for s in (3, np.int64(3))]
    vector = [FollowTheLeaderVectorEnv(num_envs=2).reset(seed=s)[0] for s in (3, np.int64(3), [3, 4])]
    vector.append(FollowTheLeaderVectorEnv(num_envs=2).reset(seed=[np.int64(3), np.uint8(4)])[0])
    parallel = formation_v1.parallel_env(n_followers=1).reset(seed=np.int64(3))[0]["follower_0"]
    np.testing.assert_array_equal(single[0], single[1])
    for v in vector:
        np.testing.assert_array_equal(v, vector[0])
    np.testing.assert_array_equal(vector[0][0], single[0])
    np.testing.assert_array_equal(parallel, single[0])


def test_env_var_lifts_the_agent_limit(monkeypatch):
    monkeypatch.setenv("VFL_ENV_MAX_AGENTS", "4")
    with pytest.raises(ValueError, match="n_followers=5 exceeds the limit of 4"):
        make_config(n_followers=5)
    make_config(n_followers=4)
    monkeypatch.setenv("VFL_ENV_MAX_AGENTS", "5")
    assert make_config(n_followers=5).n_followers == 5
    with pytest.raises(ValueError, match="num_envs=3 x n_followers=2 = 6 exceeds the limit of 5"):
        FormationVectorEnv(num_envs=3, n_followers=2)


def test_leader_pose_at_the_limit_is_accepted():
    obs, info = FollowTheLeaderEnv().reset(seed=0, options={"leader_pose": (1e6, -1e6, 3.0)})
    assert np.all(np.isfinite(obs))
    np.testing.assert_allclose(info["leader_pose"][:2], (1e6, -1e6))


def test_truncation_reports_time_limit_in_every_kind():
    env = FollowTheLeaderEnv(max_steps=2)
    env.reset(seed=0)
    env.step(Z2)
    *_, trunc, info = env.step(Z2)
    assert trunc and info["end_reason"] == vfl_env.EndReason.TIME_LIMIT
    par = _parallel(max_cycles=1)
    *_, truncs, infos = par.step({a: Z2 for a in par.agents})
    assert all(truncs.values()) and {i["end_reason"] for i in infos.values()} == {4}
    vec = _vector(max_steps=1)
    *_, vtrunc, vinfo = vec.step(np.zeros((2, 2)))
    assert vtrunc.all() and (vinfo["end_reason"] == 4).all()


def test_reset_after_an_ended_episode_steps_again():
    env = _ended(True)
    env.reset()
    assert env.step(Z2)[3] is False


def test_parallel_no_live_agents_moves_nothing():
    env = _parallel_done()
    steps = env.world.steps.copy()
    with pytest.warns(UserWarning):
        env.step({})
    np.testing.assert_array_equal(env.world.steps, steps)


def _markdown() -> str:
    rows = []
    for b in CATALOGUE:
        kind, message = _outcome(b)
        name = "no error" if kind is None else kind.__module__.replace("builtins", "").strip(".")
        name = f"{name}.{kind.__name__}".lstrip(".") if kind is not None else name
        message = message.replace("|", "\\|").replace("\n", " ")
        if len(message) > 160:
            message = message[:157] + "..."
        verb = "warns" if b.warns else "raises"
        rows.append(f"| `{b.id}` | {b.what} | {verb} `{name}`: {message} |")
    head = [
        "# Bad inputs",
        "",
        f"{len(CATALOGUE)} bad inputs to the envs and the world, each refused with an error (or, where",
        "PettingZoo documents one, a warning) that names the argument, its value and what is allowed.",
        "Every row is a case of `tests/envs/test_bad_inputs.py::test_bad_input[<id>]`, which checks the",
        "error type and that the message names the argument and its value.",
        "",
        "Generated by `PYTHONPATH=$PWD python tests/envs/test_bad_inputs.py > docs/bad-inputs.md`",
        "(the error column is what each input gives when run).",
        "",
        "Limits: `vfl_env.sim.validate.MAX_AGENTS` followers per world (`num_envs * n_followers`,",
        f"default {MAX_AGENTS}; lift it with the environment variable `VFL_ENV_MAX_AGENTS`) and",
        "`MAX_COORD` = 1e6 on user-given world coordinates (m, rad).",
        "`step()` out of order raises `vfl_env.sim.validate.ResetNeeded` (a `RuntimeError`); through",
        "`gym.make`, Gymnasium's OrderEnforcing wrapper raises `gymnasium.error.ResetNeeded` before the",
        "first reset.",
        "Seeds: any integer >= 0, never wrapped; one past 64 bits is hashed whole into the stream key",
        "(`vfl_env.sim.noise.stream_seed`, numpy's `SeedSequence`), so `reset(seed=2**64)` is not seed 0",
        "(`tests/envs/test_big_seeds.py`); seeds below 2**64 keep their v1 streams.",
        "Physical plausibility, by one rule: a setting that no camera or robot of the paper's kind can",
        "have is an error, not a warning: `dt` at most `vfl_env.sim.config.MAX_DT` = 1 s (past it the",
        "leader moves out of sight between two frames) and `noise_std` at most `MAX_NOISE_STD` = 1000 px",
        "(past it a measurement holds nothing of the leader).  Actions are real numbers: bools and",
        "strings are refused (numpy would read `True` as 1.0 and `\"0.5\"` as 0.5).  A user's maneuver",
        "whose (v, w) goes past 1e6 stops a benchmark rollout (`agents.common.rollout.MAX_LEADER_RATE`).",
        "",
        "The commands' output paths and a learned policy's files: [bad-inputs-cli.md](bad-inputs-cli.md).",
        "",
        "| test id | input | error |",
        "|---|---|---|",
    ]
    return "\n".join(head + rows) + "\n"


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    sys.stdout.write(_markdown())
