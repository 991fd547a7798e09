"""The paper's Sec. V experiment (Figs. 3 and 4): both controllers on the paper maneuver, measured.

The leader drives the ``paper`` maneuver (1 m/s straight, an unannounced turn at 0.3 rad/s on
``[10, 15)`` s, straight again) for 30 s, noise-free, at ``dt = 0.01`` (``max_steps = 3000``).
Every controller starts from the same documented offset, ``reset(options={"relative_state":
START})`` with ``START = (2.0, 0.5, 0.2)`` (x1, x2 in metres, x3 in rad) against the slot
``(1.5, 1.0)``, and gets the env it needs:

============  ===============================================  ==========================================
spec          controller                                       env
============  ===============================================  ==========================================
``fl-full``   1: feedback linearisation, leader (v, w) known   ``sensing="pose", leader_velocity="known"``
``fl-speed``  1: only the nominal speed s known (the paper's)  ``sensing="pose"``
``fl-none``   1: no feed-forward (leader-to-formation stable)  ``sensing="pose"``
``observer``  2: linear feedback on a Luenberger observer      ``sensing="position"``
============  ===============================================  ==========================================

:func:`simulate` runs the controllers as one batched rollout (:func:`agents.common.rollout.rollout`,
one single-follower vector env per controller, seed 0), :func:`metrics_of` measures a run
(:mod:`agents.benchmark.metrics`); the figures are :mod:`agents.paper.sec5_plots`, the page and the
JSON :mod:`agents.paper.sec5_report`, the command ``vfl reproduce`` (:mod:`agents.paper.reproduce`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.common.end_reason import end_reason_name
from agents.common.paper import CONVERGED, PAPER_SLOT, PAPER_TURN, SEC5_DT, SEC5_SECONDS

__all__ = ["SLOT", "START", "TURN", "THRESHOLD", "SEC5_DEFAULTS", "RUNS", "Trace", "simulate",
           "separation_bearing_error", "metrics_of"]

SLOT, TURN, THRESHOLD = PAPER_SLOT, PAPER_TURN, CONVERGED
START = (2.0, 0.5, 0.2)
#: Sec. V's ``(dt, seconds)`` by default and with ``--quick``
SEC5_DEFAULTS = {False: (SEC5_DT, SEC5_SECONDS), True: (0.05, 16.0)}

#: spec -> (label, env keywords)
RUNS: dict[str, tuple[str, dict[str, str]]] = {
    "fl-full": ("Controller 1, full feed-forward", {"sensing": "pose", "leader_velocity": "known"}),
    "fl-speed": ("Controller 1, speed feed-forward", {"sensing": "pose"}),
    "fl-none": ("Controller 1, no feed-forward (LFS)", {"sensing": "pose"}),
    "observer": ("Controller 2, observer + linear", {"sensing": "position"}),
}


@dataclass
class Trace:
    """One run's time series (sample 0 is the reset)."""

    spec: str
    t: np.ndarray  # (T,)
    error: np.ndarray  # (T,) image-plane |p - p*|
    relative_state: np.ndarray  # (T, 3)
    leader_pose: np.ndarray  # (T, 3)
    follower_pose: np.ndarray  # (T, 3)
    velocity: np.ndarray  # (T, 2) follower (v, w) applied over the step ending at t (0 at reset)
    end_reason: str


def simulate(specs: Sequence[str], dt: float, seconds: float, start: tuple[float, float, float],
             progress: Any = None) -> dict[str, Trace]:
    """Run every controller of ``specs`` on the paper maneuver from ``start``, as one batched rollout;
    ``progress`` is a tqdm bar (one tick per controller and step) or None."""
    import functools

    from agents.common.rollout import Group, rollout
    from agents.policies import make_policy

    steps = max(1, round(seconds / dt))
    specs = list(dict.fromkeys(specs))
    groups = [Group({"maneuver": "paper", "dt": dt, "max_steps": steps, "desired": SLOT, "noise_std": 0.0,
                     "dropout": 0.0, **RUNS[spec][1]}, [0], {"relative_state": tuple(start)},
                    policy=functools.partial(make_policy, spec)) for spec in specs]
    ticks = [0]

    def tick(step: Any) -> None:
        if progress is not None and step.k > 0:
            progress.update(1)
            ticks[0] += 1

    episodes = rollout(None, groups, callback=tick,
                       record=("formation_error", "relative_state", "leader_pose", "follower_pose",
                               "follower_velocity"))
    if progress is not None and ticks[0] < steps * len(specs):  # ended early: keep the bar honest
        progress.update(steps * len(specs) - ticks[0])
    traces = {}
    for spec, ep in zip(specs, episodes):
        n = int(ep.steps[0, 0]) + 1  # the samples of the episode: the reset and every step

        def series(key: str, ep=ep, n=n) -> np.ndarray:
            return ep[key][0, :n, 0]

        traces[spec] = Trace(spec=spec, t=np.arange(n) * dt, error=series("formation_error"),
                             relative_state=series("relative_state"), leader_pose=series("leader_pose"),
                             follower_pose=series("follower_pose"), velocity=series("follower_velocity"),
                             end_reason=end_reason_name(ep.end_reason[0, 0]))
    return traces


def separation_bearing_error(trace: Trace, zeta: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``(r - r*, wrap(psi - psi*))`` along a trace (ERRATA's separation and bearing)."""
    from vfl_env.sim.kinematics import wrap_angle
    from vfl_env.sim.separation_bearing import separation_bearing

    z = separation_bearing(trace.relative_state)
    z_star = separation_bearing(np.array([zeta * SLOT[0], zeta * SLOT[1], 0.0]))
    return (z[:, 0] - z_star[0]) / zeta, wrap_angle(z[:, 1] - z_star[1])


def metrics_of(trace: Trace, seconds: float) -> dict[str, Any]:
    from agents.benchmark.metrics import episode_metrics

    turn = TURN if seconds > TURN[1] else None
    m = episode_metrics(trace.t, trace.error, trace.velocity[1:], turn=turn, threshold=THRESHOLD)
    m["steps"] = int(trace.t.size - 1)
    m["end_reason"] = trace.end_reason or "truncated"
    sep, bear = separation_bearing_error(trace)
    m["final_separation_error"] = float(sep[-1])
    m["final_bearing_error"] = float(bear[-1])
    m["final_x3"] = float(trace.relative_state[-1, 2])
    m["peak_error_after_5s"] = float(np.max(trace.error[trace.t >= 5.0])) if trace.t[-1] >= 5.0 else math.nan
    return m
