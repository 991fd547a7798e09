"""Plots of ``vfl evaluate`` results (matplotlib, imported lazily): error vs time and paths."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate_tables import plural

__all__ = ["plot_errors", "plot_trajectories"]


def _save(fig, path: Path, dpi: int) -> None:
    """Save as PNG, palette-quantised (4-5x smaller for noisy traces) when Pillow is installed."""
    import io

    import matplotlib.pyplot as plt

    from agents.paths import atomic_path, save_figure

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
    """Formation error vs time, one panel per maneuver, one line per policy (median over seeds,
    band: min to max; for formations the worst follower), at ``slot``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mans, pols = bench.maneuvers, bench.policies
    rows, cols = _grid(len(mans))
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 3.4 * rows), squeeze=False, sharex=True)
    colors = _colors(pols)
    for ax, man in zip(axes.flat, mans):
        for pol in pols:
            s = bench.series.get((pol, man, slot, noise))
            if s is None:
                continue
            err = np.nanmax(s["error"], axis=2) if s["error"].shape[2] > 1 else s["error"][:, :, 0]
            with warnings.catch_warnings():  # all-NaN columns after every seed's episode ended
                warnings.simplefilter("ignore", RuntimeWarning)
                med, lo, hi = np.nanmedian(err, 0), np.nanmin(err, 0), np.nanmax(err, 0)
            ax.plot(s["t"], med, color=colors[pol], lw=1.4, label=pol)
            ax.fill_between(s["t"], lo, hi, color=colors[pol], alpha=0.15, lw=0)
        ax.set_title(man)
        ax.grid(alpha=0.3)
        ax.set_ylabel("error |p - p*| (log)")
        ax.set_yscale("log")
        ax.set_ylim(2e-3, 3.0)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    for ax in list(axes.flat)[len(mans):]:
        ax.set_visible(False)
    who = "worst follower, " if bench.n_followers > 1 else ""
    fig.suptitle(f"Formation error at slot {slot}, pixel noise {noise:g} px ({who}median over "
                 f"{plural(len(bench.settings.get('seeds', [])), 'seed')}, band min-max)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(pols), frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    _save(fig, path, dpi=100)
    return path


def plot_trajectories(bench, noise: float, path: Path, slot: str, seed_index: int = 0,
                      zoom: float = 0.5) -> Path:
    """Per maneuver, for the first seed: the world paths from above (leader black, one line per
    policy), and beside them the leader's image-plane position p within ``zoom`` of the slot p*
    (what the error measures; the paths of good followers overlap at world scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mans, pols = bench.maneuvers, bench.policies
    colors = _colors(pols)
    styles = ["-", "--", "-.", ":"]
    fig, axes = plt.subplots(len(mans), 2, figsize=(12.0, 3.9 * len(mans)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6, 1.0]})
    for (ax, axi), man in zip(axes, mans):
        leader_drawn = False
        for j, pol in enumerate(pols):
            s = bench.series.get((pol, man, slot, noise))
            if s is None:
                continue
            if not leader_drawn:
                lxy = s["leader_xy"][seed_index]
                ax.plot(lxy[:, 0], lxy[:, 1], color="black", lw=2.4, label="leader")
                ax.plot(*lxy[0], "ko", ms=5)
                for k, p_star in enumerate(s["slots"]):
                    axi.plot(*p_star, "k+", ms=16, mew=2.5, zorder=5, label="slot p*" if k == 0 else None)
                leader_drawn = True
            fxy, ixy = s["follower_xy"][seed_index], s["image_xy"][seed_index]
            for i in range(fxy.shape[1]):
                kw = {"color": colors[pol], "ls": styles[j % len(styles)], "lw": 1.3}
                ax.plot(fxy[:, i, 0], fxy[:, i, 1], label=pol if i == 0 else None, **kw)
                axi.plot(ixy[:, i, 0], ixy[:, i, 1], **kw)
                axi.plot(*ixy[0, i], "o", color=colors[pol], ms=4)
                end = np.flatnonzero(~np.isnan(fxy[:, i, 0]))
                if end.size and end[-1] < fxy.shape[0] - 1:
                    ax.plot(*fxy[end[-1], i], "x", color=colors[pol], ms=9, mew=2)
        ax.set_title(f"{man}: paths")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        axi.set_title(f"{man}: leader's image p (slot p* +- {zoom:g})")
        if leader_drawn:
            centre = s["slots"].mean(axis=0)
            half = zoom + 0.5 * float(np.ptp(s["slots"], axis=0).max())
            axi.set_xlim(centre[0] - half, centre[0] + half)
            axi.set_ylim(centre[1] - half, centre[1] + half)
        axi.set_aspect("equal")
        axi.set_xlabel("p1 (ahead)")
        axi.set_ylabel("p2 (left)")
        for a in (ax, axi):
            a.grid(alpha=0.3)
    seed = bench.settings.get("seeds", [0])[seed_index]
    fig.suptitle(f"Paths at slot {slot}, pixel noise {noise:g} px, seed {seed} "
                 "(dot: start; x: episode ended early)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    h2, l2 = axes[0, 1].get_legend_handles_labels()
    fig.legend(handles + h2, labels + l2, loc="lower center", ncol=len(labels) + len(l2), frameon=False)
    fig.tight_layout(rect=(0, 0.035, 1, 0.97))
    _save(fig, path, dpi=90)
    return path
