"""Plots of ``vfl evaluate`` results (matplotlib, imported lazily): error vs time and paths."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from agents.common.text import plural

__all__ = ["plot_errors", "plot_trajectories", "error_figure", "trajectory_figure", "leader_path"]


def _save(fig, path: Path, dpi: int) -> None:
    """Save as PNG, palette-quantised (4-5x smaller for noisy traces) when Pillow is installed."""
    import io

    import matplotlib.pyplot as plt

    from agents.common.paths import atomic_path, save_figure

    try:
        from PIL import Image
    except ImportError:
        save_figure(fig, path, dpi=dpi, format="png")
    else:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png")
        buf.seek(0)
        with atomic_path(path) as tmp:
            Image.open(buf).convert("RGB").quantize(colors=96).save(tmp, format="PNG", optimize=True)
    plt.close(fig)


def _grid(n: int) -> tuple[int, int]:  # panels for n maneuvers
    cols = min(n, 2)
    return math.ceil(n / cols), cols


def _colors(policies: list[str]) -> dict[str, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {p: cmap(i % 10) for i, p in enumerate(policies)}


def plot_errors(bench, noise: float, path: Path, slot: str) -> Path:
    """Save :func:`error_figure` as a PNG at ``path``."""
    _save(error_figure(bench, noise, slot), path, dpi=100)
    return path


def error_figure(bench, noise: float, slot: str):
    """Formation error vs time, one panel per maneuver, one line per policy (median over seeds,
    band: min to max; for formations the worst follower), at ``slot``; the matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mans, pols = bench.maneuvers, bench.policies
    rows, cols = _grid(len(mans))
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 1.0 + 3.0 * rows), squeeze=False, sharex=True,
                             layout="constrained")
    colors = _colors(pols)
    floor = _error_floor(bench, slot, noise)
    for ax, man in zip(axes.flat, mans):
        for pol in pols:
            s = bench.series.get((pol, man, slot, noise))
            if s is None:
                continue
            with warnings.catch_warnings():  # all-NaN columns after every follower's or seed's end
                warnings.simplefilter("ignore", RuntimeWarning)
                err = np.nanmax(s["error"], axis=2) if s["error"].shape[2] > 1 else s["error"][:, :, 0]
                med, lo, hi = np.nanmedian(err, 0), np.nanmin(err, 0), np.nanmax(err, 0)
            ax.plot(s["t"], med, color=colors[pol], lw=1.4, label=pol)
            ax.fill_between(s["t"], lo, hi, color=colors[pol], alpha=0.15, lw=0)
        ax.set_title(man)
        ax.grid(alpha=0.3)
        ax.set_ylabel("error |p - p*| (log)")
        ax.set_yscale("log")
        ax.set_ylim(floor, 3.0)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    for ax in list(axes.flat)[len(mans):]:
        ax.set_visible(False)
    who = "worst follower, " if bench.n_followers > 1 else ""
    fig.suptitle(f"Formation error at slot {slot}, pixel noise {noise:g} px\n({who}median over "
                 f"{plural(len(bench.settings.get('seeds', [])), 'seed')}, band min-max; "
                 "a line stops when every seed's episode has ended)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=legend_columns(fig, labels), frameon=False)
    return fig


def _error_floor(bench, slot: str, noise: float) -> float:
    """The bottom of the log error axis: a decade under the smallest error drawn, within [1e-5, 2e-3]."""
    smallest = [np.nanmin(np.where(s["error"] > 0, s["error"], np.nan)) for (_, _, sl, nz), s in
                bench.series.items() if sl == slot and nz == noise and np.any(s["error"] > 0)]
    return float(np.clip(0.3 * min(smallest), 1e-5, 2e-3)) if smallest else 2e-3


def leader_path(bench, maneuver: str, slot: str, noise: float, seed_index: int = 0) -> np.ndarray | None:
    """The leader's world path ``(T, 2)`` in one scenario and seed: the longest one recorded.

    Under common random numbers every policy meets the same leader, but a run stops recording when
    its episode ends (a follower lost sight, say); the longest run has the whole path.
    """
    best = None
    for pol in bench.policies:
        s = bench.series.get((pol, maneuver, slot, noise))
        if s is None:
            continue
        xy = s["leader_xy"][seed_index]
        if best is None or np.isfinite(xy[:, 0]).sum() > np.isfinite(best[:, 0]).sum():
            best = xy
    return best


def plot_trajectories(bench, noise: float, path: Path, slot: str, seed_index: int = 0,
                      zoom: float = 0.5) -> Path:
    """Save :func:`trajectory_figure` as a PNG at ``path``."""
    _save(trajectory_figure(bench, noise, slot, seed_index, zoom), path, dpi=90)
    return path


def trajectory_figure(bench, noise: float, slot: str, seed_index: int = 0, zoom: float = 0.5):
    """Per maneuver, for one seed: the world paths from above (the leader's whole path black, one
    line per policy), and beside them the leader's image-plane position p within ``zoom`` of the
    slot p* (what the error measures; the paths of good followers overlap at world scale); the
    matplotlib Figure, with one legend for every panel (leader, policies, slot p*)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mans, pols = bench.maneuvers, bench.policies
    colors = _colors(pols)
    fig, axes = plt.subplots(len(mans), 2, figsize=(12.0, 3.9 * len(mans)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6, 1.0]})
    drawn: list[str] = []
    slots = None
    for (ax, axi), man in zip(axes, mans):
        slots = _maneuver_panels(ax, axi, bench, man, slot, noise, seed_index, zoom, colors, drawn, slots)
    seed = bench.settings.get("seeds", [0])[seed_index]
    fig.suptitle(f"Paths at slot {slot}, pixel noise {noise:g} px, seed {seed} "
                 "(dot: start; x: episode ended early)")
    _trajectory_legend(fig, colors, pols, drawn)
    return fig


_STYLES = ["-", "--", "-.", ":"]


def _maneuver_panels(ax, axi, bench, man: str, slot: str, noise: float, seed_index: int, zoom: float,
                     colors: dict[str, Any], drawn: list[str], slots: np.ndarray | None) -> np.ndarray | None:
    """One row of :func:`trajectory_figure`: the paths (``ax``) and the leader's image (``axi``) of
    maneuver ``man``; appends the policies drawn to ``drawn``; returns the slots drawn (``slots`` if
    none of this maneuver's runs was recorded)."""
    lxy = leader_path(bench, man, slot, noise, seed_index)
    if lxy is not None:
        ax.plot(lxy[:, 0], lxy[:, 1], color="black", lw=2.4, label="leader")
        ax.plot(*lxy[0], "ko", ms=5)
    for j, pol in enumerate(bench.policies):
        s = bench.series.get((pol, man, slot, noise))
        if s is None:
            continue
        slots = s["slots"]
        if pol not in drawn:
            drawn.append(pol)
        fxy, ixy = s["follower_xy"][seed_index], s["image_xy"][seed_index]
        for i in range(fxy.shape[1]):
            kw = {"color": colors[pol], "ls": _STYLES[j % len(_STYLES)], "lw": 1.3}
            ax.plot(fxy[:, i, 0], fxy[:, i, 1], label=pol if i == 0 else None, **kw)
            axi.plot(ixy[:, i, 0], ixy[:, i, 1], **kw)
            axi.plot(*ixy[0, i], "o", color=colors[pol], ms=4)
            end = np.flatnonzero(~np.isnan(fxy[:, i, 0]))
            if end.size and end[-1] < fxy.shape[0] - 1:
                ax.plot(*fxy[end[-1], i], "x", color=colors[pol], ms=9, mew=2)
    if slots is not None:
        axi.plot(slots[:, 0], slots[:, 1], "k+", ms=16, mew=2.5, ls="none", zorder=5, label="slot p*")
        centre = slots.mean(axis=0)
        half = zoom + 0.5 * float(np.ptp(slots, axis=0).max())
        axi.set_xlim(centre[0] - half, centre[0] + half)
        axi.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_title(f"{man}: paths")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    axi.set_title(f"{man}: leader's image p (slot p* \u00b1 {zoom:g})")
    axi.set_aspect("equal")
    axi.set_xlabel("p1 (ahead)")
    axi.set_ylabel("p2 (left)")
    for a in (ax, axi):
        a.grid(alpha=0.3)
    return slots


def legend_columns(fig, labels: list[str], most: int = 8) -> int:
    """How many legend columns fit ``fig``'s width for ``labels`` (about 7 characters of legend text
    per inch at these sizes, a line sample included), at most ``most``: a figure's legend is never
    wider than the figure."""
    widest = max((len(label) for label in labels), default=1) + 6
    return max(1, min(len(labels), most, int(fig.get_figwidth() * 7 // widest)))


def _trajectory_legend(fig, colors: dict[str, Any], pols: list[str], drawn: list[str]) -> None:
    """One legend under every panel (leader, the policies drawn, slot p*), and the layout above it."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="black", lw=2.4, label="leader")]
    handles += [Line2D([], [], color=colors[p], ls=_STYLES[pols.index(p) % len(_STYLES)], lw=1.3, label=p)
                for p in drawn]
    handles.append(Line2D([], [], color="black", marker="+", ms=12, mew=2.5, ls="none", label="slot p*"))
    per_row = legend_columns(fig, [h.get_label() for h in handles], most=9)
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), per_row), frameon=False)
    legend_inches = 0.32 * math.ceil(len(handles) / per_row) + 0.1  # a legend row is about 0.3 inch
    fig.tight_layout(rect=(0, legend_inches / fig.get_figheight(), 1, 1 - 0.4 / fig.get_figheight()))
