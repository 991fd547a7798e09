"""``vfl reproduce``: the paper's Sec. V experiment (Figs. 3 and 4) and its claims, measured.

By default it runs everything: Sec. V (below) and the four claims of :mod:`agents.paper.claims` (string
stability, leader-to-formation stability, domain of attraction, sensitivity to noise and sampling),
in a few minutes.  ``--only PART ...`` runs a subset (``sec5``, ``string``, ``lfs``, ``attraction``,
``sensitivity``); ``--quick`` runs small versions of all of them (seconds; for tests), which is not
what the committed pages show.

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

Writes to ``--out`` (default ``docs/reproduce``): ``fig3_errors.png`` (image-plane error of every
controller, and controller 1's separation and bearing errors), ``fig4_trajectories.png`` (world
paths of the leader and each follower), ``README.md`` (setup, the metrics table, see
:mod:`agents.benchmark.metrics`, and every claim next to its measured numbers), ``claims/`` (one page per
claim with its settings, tables and figures, and ``claims/README.md``) and, with ``--json PATH``,
the numbers as JSON.  ``--dt``, ``--seconds``, ``--start`` and ``--policies`` set the Sec. V run
only; the claims' settings are documented on their pages (``agents/paper/claims/*.py``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.common.end_reason import end_reason_name
from agents.common.jsonable import jsonable
from agents.common.paper import CONVERGED, PAPER_SLOT, PAPER_TURN, SEC5_DT, SEC5_SECONDS, SETTLE_TIME
from agents.common.paths import (
    check_distinct,
    check_output_dir,
    check_output_file,
    save_figure,
    write_json,
    write_text,
)

SLOT, TURN, THRESHOLD = PAPER_SLOT, PAPER_TURN, CONVERGED
START = (2.0, 0.5, 0.2)
#: what ``--only`` can choose: the Sec. V run and the claims of ``agents.paper.claims``
PARTS = ("sec5", "string", "lfs", "attraction", "sensitivity")
#: Sec. V's ``(dt, seconds)`` by default and with ``--quick``
SEC5_DEFAULTS = {False: (SEC5_DT, SEC5_SECONDS), True: (0.05, 16.0)}

#: spec -> (label, env keywords)
RUNS: dict[str, tuple[str, dict[str, str]]] = {
    "fl-full": ("Controller 1, full feed-forward", {"sensing": "pose", "leader_velocity": "known"}),
    "fl-speed": ("Controller 1, speed feed-forward", {"sensing": "pose"}),
    "fl-none": ("Controller 1, no feed-forward (LFS)", {"sensing": "pose"}),
    "observer": ("Controller 2, observer + linear", {"sensing": "position"}),
}
COLORS = {"fl-full": "tab:blue", "fl-speed": "tab:orange", "fl-none": "tab:green", "observer": "tab:red"}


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


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "reproduce",
        help="the paper's Sec. V experiment (Figs. 3-4) and its claims, measured",
        description="The paper's Sec. V experiment (Figs. 3 and 4): runs controller 1 (fl-full, "
        "fl-speed, fl-none) and controller 2 (observer) on the paper maneuver (30 s, unannounced "
        "turn on [10, 15) s) from one start; then measures the paper's claims (string stability, "
        "leader-to-formation stability, domain of attraction, sensitivity to pixel noise and "
        "sampling) with all four controllers. Writes figures, markdown pages and optionally JSON. "
        "The default run takes a few minutes; --quick runs small versions in seconds.",
    )
    parser.add_argument("--out", type=Path, default=Path("docs/reproduce"),
                        help="output directory for the PNGs, README.md and claims/ (default: docs/reproduce)")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the metrics as JSON to PATH")
    parser.add_argument("--only", nargs="+", choices=PARTS, default=None, metavar="PART",
                        help=f"run only these parts, of {', '.join(PARTS)} (default: all); README.md is "
                        "written when sec5 runs, claims/README.md when every claim does")
    parser.add_argument("--quick", action="store_true",
                        help="small versions of everything (few starts, short runs, coarse dt): for tests")
    parser.add_argument("--dt", type=float, default=None,
                        help="Sec. V control period in s (default: 0.01; 0.05 with --quick)")
    parser.add_argument("--seconds", type=float, default=None,
                        help="Sec. V simulated time in s (default: 30, the paper's run; 16 with --quick)")
    parser.add_argument("--start", type=float, nargs=3, default=START, metavar=("X1", "X2", "X3"),
                        help="initial relative state (m, m, rad) (default: 2.0 0.5 0.2)")
    parser.add_argument("--policies", nargs="+", default=list(RUNS), choices=list(RUNS),
                        help="which controllers to run (default: all four)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    parser.add_argument("--no-progress", "--no-progress-bar", dest="no_progress",
                        action="store_true", help="no progress bar")
    return parser


def simulate(spec: str, dt: float, seconds: float, start: tuple[float, float, float],
             progress: Any = None) -> Trace:
    """Run ``spec`` on the paper maneuver from ``start``; ``progress`` is a tqdm bar or None."""
    import gymnasium as gym

    import vfl_env  # noqa: F401  (registers the id)
    from agents.policies import make_policy

    steps = max(1, round(seconds / dt))
    env = gym.make("vfl_env/FollowTheLeader-v1", maneuver="paper", dt=dt, max_steps=steps,
                   desired=SLOT, noise_std=0.0, dropout=0.0, **RUNS[spec][1])
    policy = make_policy(spec, env)
    obs, info = env.reset(seed=0, options={"relative_state": tuple(start)})
    infos = [info]
    state, episode_start = None, True
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start)
        episode_start = False
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if progress is not None:
            progress.update(1)
        if terminated or truncated:
            break
    env.close()
    if progress is not None and len(infos) - 1 < steps:  # ended early: keep the bar honest
        progress.update(steps - (len(infos) - 1))
    return Trace(
        spec=spec,
        t=np.arange(len(infos)) * dt,
        error=np.array([i["formation_error"] for i in infos]),
        relative_state=np.array([i["relative_state"] for i in infos]),
        leader_pose=np.array([i["leader_pose"] for i in infos]),
        follower_pose=np.array([i["follower_pose"] for i in infos]),
        velocity=np.array([i["follower_velocity"] for i in infos]),
        end_reason=end_reason_name(infos[-1]["end_reason"]),
    )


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
    after = trace.t >= SETTLE_TIME
    m["peak_error_after_5s"] = float(np.max(trace.error[after])) if after.any() else math.nan
    return m


# ------------------------------------------------------------------------------------------ plots
def _shade_turn(ax: Any, t_end: float) -> None:
    if t_end > TURN[0]:
        ax.axvspan(TURN[0], min(TURN[1], t_end), color="0.85", zorder=0, lw=0)


def plot_errors(traces: dict[str, Trace], path: Path) -> None:
    """Fig. 3 analogue: image-plane error (linear and log scale), controller 1's (r, psi) errors."""
    from matplotlib.figure import Figure

    fl = [s for s in traces if s.startswith("fl-")]
    heights = [3.0, 1.9] + ([2.2, 2.2] if fl else [])
    fig = Figure(figsize=(8, sum(heights) + 0.7), layout="constrained")
    axes = fig.subplots(len(heights), 1, sharex=True, squeeze=False,
                        gridspec_kw={"height_ratios": heights})[:, 0]
    t_end = max(tr.t[-1] for tr in traces.values())
    for ax in axes:
        _shade_turn(ax, t_end)
        ax.grid(True, alpha=0.3)
        ax.set_xlim(0, t_end)
    for spec, tr in traces.items():
        for ax in axes[:2]:
            ax.plot(tr.t, tr.error, color=COLORS[spec], lw=1.4, label=RUNS[spec][0])
    for ax in axes[:2]:
        ax.axhline(THRESHOLD, color="0.3", lw=0.9, ls="--", label=f"{100 * THRESHOLD:.0f} cm (settling)")
    axes[1].axhline(0.01, color="0.3", lw=0.9, ls=":", label="1 cm")
    axes[0].set_ylabel(r"$|p - p^*|$ (m)")
    axes[0].set_title("(a) image-plane formation error; the leader turns in the shaded interval")
    axes[0].set_ylim(bottom=0)
    axes[0].legend(fontsize=8, loc="upper right", framealpha=0.95)
    axes[1].set_yscale("log")
    axes[1].set_ylim(1e-4, 2.0)
    axes[1].set_ylabel(r"$|p - p^*|$ (m), log")
    axes[1].set_title("(b) the same on a log scale")
    axes[1].legend(handles=axes[1].get_lines()[-2:], fontsize=8, loc="lower left", framealpha=0.95)
    if fl:
        for spec in fl:
            sep, bear = separation_bearing_error(traces[spec])
            axes[2].plot(traces[spec].t, sep, color=COLORS[spec], lw=1.4, label=RUNS[spec][0])
            axes[3].plot(traces[spec].t, bear, color=COLORS[spec], lw=1.4, label=RUNS[spec][0])
        axes[2].set_ylabel(r"$r - r^*$ (m)")
        axes[2].set_title("(c) controller 1: separation error")
        axes[3].set_ylabel(r"$\psi - \psi^*$ (rad)")
        axes[3].set_title(r"(d) controller 1: bearing error ($\psi$: the follower's bearing in the "
                          "leader's frame)")
        for ax, loc in ((axes[2], "center right"), (axes[3], "lower right")):
            ax.axhline(0.0, color="0.4", lw=0.8)
            ax.legend(fontsize=8, loc=loc, framealpha=0.95)
    axes[-1].set_xlabel("time t (s)")
    save_figure(fig, path, dpi=90)


def plot_trajectories(traces: dict[str, Trace], path: Path) -> None:
    """Fig. 4 analogue: world paths with poses every 5 s, whole run and a zoom on the turn."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure(figsize=(11, 6.2), layout="constrained")
    axes = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.15]})
    first = next(iter(traces.values()))
    leader = first.leader_pose
    dt = first.t[1] - first.t[0] if first.t.size > 1 else 1.0
    turn = (first.t >= TURN[0]) & (first.t < TURN[1])

    def poses(ax, xy_theta: np.ndarray, color: str, size: float, every: float) -> None:
        for k in range(0, len(xy_theta), max(1, int(round(every / dt)))):
            x, y, th = xy_theta[k]
            ax.plot(x, y, marker=(3, 0, np.degrees(th) - 90), ms=size, color=color, ls="none")

    for ax, every in zip(axes, (5.0, 1.0)):
        ax.plot(leader[:, 0], leader[:, 1], color="k", lw=2.2)
        if turn.any():
            ax.plot(leader[turn, 0], leader[turn, 1], color="k", lw=6, alpha=0.2, solid_capstyle="butt")
        poses(ax, leader, "k", 9, every)
        for spec, tr in traces.items():
            ax.plot(tr.follower_pose[:, 0], tr.follower_pose[:, 1], color=COLORS[spec], lw=1.3)
            poses(ax, tr.follower_pose, COLORS[spec], 7, every)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("world x (m)")
        ax.set_ylabel("world y (m)")
    axes[0].set_title("(a) whole run; poses every 5 s")
    if turn.any():  # zoom: the turn and two seconds either side
        near = (first.t >= TURN[0] - 2.0) & (first.t < TURN[1] + 2.0)
        pts = np.concatenate([leader[near, :2]] + [tr.follower_pose[near[: len(tr.t)], :2]
                                                   for tr in traces.values()])
        lo, hi = pts.min(axis=0) - 0.5, pts.max(axis=0) + 0.5
        axes[1].set_xlim(lo[0], hi[0])
        axes[1].set_ylim(lo[1], hi[1])
        axes[1].set_title(f"(b) the turn, {TURN[0] - 2:g}-{TURN[1] + 2:g} s; poses every 1 s")
    handles = [Line2D([], [], color="k", lw=2.2, label="leader"),
               Line2D([], [], color="k", lw=6, alpha=0.2, label="leader turning (10-15 s)")]
    handles += [Line2D([], [], color=COLORS[s], lw=1.3, label=f"follower, {RUNS[s][0]}") for s in traces]
    handles.append(Line2D([], [], color="0.3", marker=(3, 0, -90), ls="none", ms=8,
                          label="pose (triangle points along the heading)"))
    fig.legend(handles=handles, fontsize=8, loc="outside lower center", ncol=4, frameon=False)
    fig.suptitle("Leader and follower trajectories (leader starts at the origin heading +x)")
    save_figure(fig, path, dpi=90)


# ----------------------------------------------------------------------------------------- report
def _fmt(value: float, unit: str = "", digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "not settled"
    return f"{value:.{digits}f}{unit}"


def markdown(results: dict[str, dict[str, Any]], args: argparse.Namespace, plots: bool,
             claims: dict[str, dict[str, Any]] | None = None) -> str:
    dt, seconds = args.dt, args.seconds
    x1, x2, x3 = args.start
    lines = [
        "# Cowan et al. (IROS 2003) reproduced: Sec. V" + (" and the paper's claims, measured" if claims
                                                           else ": both controllers on the paper maneuver"),
        "",
        f"Generated by `{_command(args)}` (`agents/cli/reproduce.py`"
        + (", `agents/paper/claims/`" if claims else "") + "); rerun it to refresh this page"
        + (", `claims/`" if claims else "")
        + (f" and `{args.json.name}` (the same numbers as JSON)." if args.json is not None else "."),
        "",
    ]
    if getattr(args, "quick", False):
        lines += ["**Quick mode**: small settings (few starts, short runs, coarse dt), for tests; the "
                  "numbers below are not the committed results.", ""]
    if claims:
        from agents.paper.claims import overview

        lines += ["Contents: [Sec. V](#sec-v-both-controllers-on-the-paper-maneuver) (Figs. 3 and 4) and "
                  "[the paper's claims, measured](#the-papers-claims-measured):", ""]
        lines += overview(claims, "claims/")[:len(claims) + 2]
        lines += [""]
    lines += [
        "## Sec. V: both controllers on the paper maneuver",
        "",
        f"Setup: leader maneuver `paper` (1 m/s; turn at 0.3 rad/s on [10, 15) s, unannounced), "
        f"{seconds:g} s at dt = {dt:g} s ({round(seconds / dt)} steps), no image noise, no dropout. "
        f"Slot (x1\\*, x2\\*) = {SLOT}, start `reset(options={{\"relative_state\": ({x1:g}, {x2:g}, "
        f"{x3:g})}})` for every controller (image error {math.hypot(x1 - SLOT[0], x2 - SLOT[1]):.3f} "
        "m at t = 0). delta = 0.2 m, zeta = 1 m, v_max = w_max = 2, r_min = 0.5, r_max = 4 (the env "
        "defaults). Each policy is built with `agents.policies.make_policy(spec, env)` with default "
        "gains (`baselines/`).",
        "",
        "Metrics (`agents/benchmark/metrics.py`) of the image-plane error e = |p - p\\*| (m): RMS over "
        f"[0, {seconds:g}] s, peak during the turn [10, 15) s, final value, settling time after the "
        f"turn (last time e > {100 * THRESHOLD:.0f} cm, counted from t = 15 s), and the largest |v_f| "
        "(m/s) and |w_f| (rad/s) applied (the limits are 2).",
        "",
        "| controller | spec | env | RMS e | peak e in turn | final e | settling after turn (s) "
        "| peak abs v_f | peak abs w_f | end |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for spec, m in results.items():
        env = ", ".join(f"{k}={v}" for k, v in RUNS[spec][1].items())
        lines.append(
            f"| {RUNS[spec][0]} | `{spec}` | {env} | {_fmt(m['rms_error'])} | "
            f"{_fmt(m.get('peak_error_turn', math.nan))} | {_fmt(m['final_error'], digits=4)} | "
            f"{_fmt(m.get('settling_time', math.nan), digits=2)} | {_fmt(m['peak_v'], digits=2)} | "
            f"{_fmt(m['peak_w'], digits=2)} | {m['end_reason']} |"
        )
    lines += ["", "### The paper's Sec. V claims in this run", ""]
    lines += sec5_claims(results)
    if plots:
        lines += ["", "### Figures", "",
                  "Fig. 3 analogue: image-plane error of every controller, linear (a) and log (b) "
                  "scale, and controller 1's separation (c) and bearing (d) errors; the turn is "
                  "shaded."
                  + (" `fl-full` and `fl-speed` coincide before the turn, where the leader's "
                     "velocity is exactly (s, 0)." if {"fl-full", "fl-speed"} <= set(results) else ""),
                  "",
                  "![Fig. 3 analogue](fig3_errors.png)", "",
                  "Fig. 4 analogue: world trajectories of the leader and each follower.", "",
                  "![Fig. 4 analogue](fig4_trajectories.png)"]
    if claims:
        from agents.paper.claims import overview

        lines += ["", "## The paper's claims, measured", "",
                  "Each claim on its own page under [`claims/`](claims/README.md), with every setting "
                  "(dt, duration, maneuvers, starts, success criterion), the tables and the figures. "
                  "All four controllers, each in the env its spec needs "
                  "(`agents.policies.ENV_REQUIREMENTS`), with default gains; batched runs, one policy "
                  "instance predicting for every env (`agents/paper/claims/rollout.py`).", ""]
        lines += overview(claims, "claims/")
    return "\n".join(lines) + "\n"


def sec5_claims(results: dict[str, dict[str, Any]]) -> list[str]:
    """Bullets checking the paper's Sec. IV-V claims against the measured numbers."""
    out = []
    done = [s for s, m in results.items() if m["final_error"] < 0.01]
    not_done = [s for s in results if s not in done]
    clean = all(m["end_reason"] == "truncated" for m in results.values())
    out.append(
        "- *\"Both the linear and nonlinear controllers keep up with the leader and when the leader "
        "completes its maneuver, both followers asymptotically converge to the desired formation\"*: "
        + ("no run lost sight of the leader or collided; " if clean else "some run ended early; ")
        + "final image error below 1 cm for " + (", ".join(f"`{s}`" for s in done) or "none")
        + (" (holds for both controllers)" if "observer" in done and any(s.startswith("fl-") for s in done)
           else "")
        + ("; not for " + ", ".join(f"`{s}` ({results[s]['final_error']:.3f} m)" for s in not_done)
           if not_done else "") + "."
    )
    fl_done = [s for s in done if s.startswith("fl-")]
    if fl_done:
        x3 = max(abs(results[s]["final_x3"]) for s in fl_done)
        out.append(
            "- *Stable internal dynamics of controller 1* (delta * s > 0): the relative heading x3 "
            f"returns to 0 (largest final |x3| {x3:.1e} rad over {', '.join(f'`{s}`' for s in fl_done)})."
        )
    if "fl-none" in results:
        m = results["fl-none"]
        out.append(
            "- *Leader-to-formation stability without feed-forward* (eq. 24, only a bound is promised): "
            f"bounded, largest image error {_fmt(m['peak_error_after_5s'])} m after the initial "
            f"transient (t >= 5 s; {_fmt(m['peak_error'])} m overall), but not convergent: the "
            "leader's velocity is the disturbance G d, which the bounded navigation-function gradient "
            f"balances only at an offset (final separation error {m['final_separation_error']:+.3f} m, "
            f"bearing error {m['final_bearing_error']:+.3f} rad, image error {m['final_error']:.3f} m)."
        )
    ref = "fl-speed" if "fl-speed" in results else next((s for s in results if s.startswith("fl-")), None)
    if ref is not None and "observer" in results:
        a, b = results[ref], results["observer"]
        ratio_rms = a["rms_error"] / b["rms_error"]
        similar = max(ratio_rms, 1 / ratio_rms) < 1.5
        turn = ""
        if "peak_error_turn" in a and "peak_error_turn" in b:
            turn = f" and {a['peak_error_turn'] / b['peak_error_turn']:.1f}x its peak in the turn"
        setting = " in the paper's setting" if ref == "fl-speed" else ""
        out.append(
            "- *\"In both cases, the performance was similar\"*: "
            + ("holds" if similar else "does not hold for the image-plane error")
            + f" here. Controller 1{setting} (`{ref}`) has {ratio_rms:.1f}x the RMS "
            f"error of controller 2{turn}; peak |v_f|, |w_f| "
            f"{a['peak_v']:.2f}, {a['peak_w']:.2f} against {b['peak_v']:.2f}, {b['peak_w']:.2f} "
            "(limits 2, 2)."
            + (f" Settling after the turn: {_fmt(a['settling_time'], digits=2)} s against "
               f"{_fmt(b['settling_time'], digits=2)} s." if "settling_time" in a else "")
        )
    if "fl-full" in results:
        m = results["fl-full"]
        out.append(
            "- Why: controller 1 regulates separation and bearing (ERRATA's psi, the follower's "
            "bearing in the *leader's* frame), a slot fixed to the leader. With full feed-forward "
            "they stay at their set points through the turn (Fig. 3 c, d), yet the *image* error "
            f"peaks at {_fmt(m.get('peak_error_turn', math.nan))} m: in a steady turn the follower's "
            "heading lags the leader's (the internal dynamics settle at x3 != 0), which rotates the "
            "leader's image. Controller 2 regulates the image position itself (its feed-forward "
            "sets x3 = (x1\\* + delta) w_l / s), so its turn error only reflects how fast the observer "
            "picks up the unannounced turn rate, and the settling after the turn how fast it "
            "notices that the turn has ended."
        )
    return out


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this output (as far as the pages depend on it)."""
    out = "vfl reproduce"
    if getattr(args, "quick", False):
        out += " --quick"
    if getattr(args, "only", None):
        out += " --only " + " ".join(args.only)
    if args.json is not None:
        out += f" --json {args.json}"
    return out


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    default_dt, default_seconds = SEC5_DEFAULTS[bool(args.quick)]
    args.dt = default_dt if args.dt is None else args.dt
    args.seconds = default_seconds if args.seconds is None else args.seconds
    if not (math.isfinite(args.dt) and args.dt > 0):
        raise SystemExit(f"vfl reproduce: --dt must be > 0, got {args.dt}")
    if not (math.isfinite(args.seconds) and args.seconds >= args.dt):
        raise SystemExit(f"vfl reproduce: --seconds must be >= --dt, got {args.seconds}")
    try:  # before any work: a bad path would otherwise fail only after the whole run
        check_output_dir("--out", args.out)
        check_output_file("--json", args.json)
        check_distinct({"--out": args.out, "--json": args.json})
    except ValueError as exc:
        raise SystemExit(f"vfl reproduce: {exc}") from exc
    parts = list(dict.fromkeys(args.only or PARTS))
    claims = [p for p in parts if p != "sec5"]
    plots = not args.no_plots
    args.out.mkdir(parents=True, exist_ok=True)
    tic = time.perf_counter()
    elapsed: dict[str, float] = {}
    steps = max(1, round(args.seconds / args.dt))
    results: dict[str, dict[str, Any]] | None = None
    if "sec5" in parts:
        specs = list(dict.fromkeys(args.policies))
        traces: dict[str, Trace] = {}
        with tqdm(total=steps * len(specs), desc="vfl reproduce: Sec. V", unit="step",
                  disable=args.no_progress) as bar:
            for spec in specs:
                bar.set_postfix_str(spec)
                try:
                    traces[spec] = simulate(spec, args.dt, args.seconds, tuple(args.start), bar)
                except ValueError as exc:  # a bad --start or --dt, said by the env or the policy
                    print(f"vfl reproduce: {spec}: {exc}", file=sys.stderr)
                    return 2
        results = {spec: metrics_of(tr, args.seconds) for spec, tr in traces.items()}
        if plots:
            plot_errors(traces, args.out / "fig3_errors.png")
            plot_trajectories(traces, args.out / "fig4_trajectories.png")
        elapsed["sec5"] = time.perf_counter() - tic
    claim_results: dict[str, dict[str, Any]] = {}
    if claims:
        from agents.paper.claims import run_claims

        claim_results = run_claims(args.out / "claims", claims, quick=args.quick,
                                   progress=not args.no_progress, plots=plots)
        elapsed.update({c: r["elapsed_s"] for c, r in claim_results.items()})
    if results is not None:
        write_text(args.out / "README.md", markdown(results, args, plots, claim_results))
    elapsed["total"] = time.perf_counter() - tic
    if args.json is not None:
        payload: dict[str, Any] = {"command": _command(args), "quick": bool(args.quick), "parts": parts}
        if results is not None:
            payload.update({
                "experiment": "paper Sec. V",
                "maneuver": "paper", "dt": args.dt, "seconds": args.seconds, "steps": steps,
                "slot": list(SLOT), "start": list(args.start), "turn": list(TURN),
                "settling_threshold": THRESHOLD,
                "runs": {spec: {"label": RUNS[spec][0], "env": RUNS[spec][1], **jsonable(m)}
                         for spec, m in results.items()},
                "figures": ["fig3_errors.png", "fig4_trajectories.png"] if plots else [],
            })
        if claim_results:
            payload["claims"] = {c: jsonable({k: r[k] for k in ("verdict", "settings", "summary", "records",
                                                                  "files")})
                                 for c, r in claim_results.items()}
        payload["elapsed_s"] = {k: round(v, 1) for k, v in elapsed.items()}
        write_json(args.json, payload, indent=2)
    if results is not None:
        width = max(len(RUNS[s][0]) for s in results)
        print(f"{'controller':{width}s}  RMS e   peak(turn)  final e   settle(s)  |v|max  |w|max")
        for spec, m in results.items():
            print(f"{RUNS[spec][0]:{width}s}  {_fmt(m['rms_error'])}   "
                  f"{_fmt(m.get('peak_error_turn', math.nan)):>10s}  "
                  f"{_fmt(m['final_error'], digits=4):>7s}   "
                  f"{_fmt(m.get('settling_time', math.nan), digits=2):>9s}  "
                  f"{_fmt(m['peak_v'], digits=2):>6s}  {_fmt(m['peak_w'], digits=2):>6s}")
    for claim, r in claim_results.items():
        print(f"claim {claim}: holds here? {r['verdict']['holds']} (claims/{r['files'][0]})")
    times = ", ".join(f"{k} {v:.1f} s" for k, v in elapsed.items() if k != "total")
    written = ([f"{args.out}/README.md"] if results is not None else []) \
        + ([f"{args.out}/claims/"] if claim_results else []) + ([str(args.json)] if args.json else [])
    print(f"wrote {', '.join(written)}" + (" and the figures" if plots else "")
          + f" in {elapsed['total']:.1f} s ({times})")
    return 0
