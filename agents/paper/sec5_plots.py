"""The figures of the Sec. V experiment (:mod:`agents.paper.sec5`): Figs. 3 and 4 analogues."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.common.paths import save_figure
from agents.paper.sec5 import RUNS, THRESHOLD, TURN, Trace, separation_bearing_error

__all__ = ["COLORS", "plot_errors", "plot_trajectories"]

COLORS = {"fl-full": "tab:blue", "fl-speed": "tab:orange", "fl-none": "tab:green", "observer": "tab:red"}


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
