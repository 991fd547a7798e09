"""The claims' figures (matplotlib's object API, no pyplot state; one PNG per call)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["COLORS", "LABELS", "plot_string", "plot_string_series", "plot_lfs", "plot_attraction",
           "plot_sensitivity"]

COLORS = {"fl-full": "tab:blue", "fl-speed": "tab:orange", "fl-none": "tab:green", "observer": "tab:red"}
LABELS = {"fl-full": "fl-full (ctrl 1, leader v, w known)", "fl-speed": "fl-speed (ctrl 1, speed s known)",
          "fl-none": "fl-none (ctrl 1, no feed-forward)", "observer": "observer (ctrl 2, linear)"}
OUTCOME_STYLE = {"success": ("tab:green", "o", "success (reached the slot)"),
                 "reached_ref": ("tab:olive", "D", "reached its own offset equilibrium (fl-none)"),
                 "not_converged": ("tab:orange", "s", "not converged (no termination)"),
                 "collision": ("tab:red", "X", "collision (r < r_min)"),
                 "lost_sight": ("tab:purple", "^", "lost sight (r > r_max)")}
DPI = 90
#: ratios above this are drawn as an arrow at the top of the amplification panels
RATIO_CAP = 4.0


def _figure(w: float, h: float):
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _save(fig: Any, path: Path) -> Path:
    from agents.common.paths import save_figure

    return save_figure(fig, path, dpi=DPI)


def _rows(records: list[dict], **match: Any) -> list[dict]:
    return [r for r in records if all(r.get(k) == v for k, v in match.items())]


# ------------------------------------------------------------------------------- string stability
def plot_string(records: list[dict], path: Path) -> Path:
    """Peak error vs follower index (image and slot error) and the follower-to-follower ratios."""
    geometries = list(dict.fromkeys(r["geometry"] for r in records))
    specs = list(dict.fromkeys(r["controller"] for r in records))
    fig = _figure(5.2 * len(geometries), 7.6)
    axes = fig.subplots(2, len(geometries), squeeze=False, sharex=True)
    for col, geometry in enumerate(geometries):
        top, bottom = axes[0, col], axes[1, col]
        slot = _rows(records, geometry=geometry)[0]["slot"]
        for spec in specs:
            rs = _rows(records, geometry=geometry, controller=spec)
            idx = [r["follower"] for r in rs]
            top.plot(idx, [r["peak"] for r in rs], color=COLORS[spec], marker="o", lw=1.6,
                     label=LABELS[spec])
            top.plot(idx, [r["peak_slot"] for r in rs], color=COLORS[spec], marker="s", ms=4, lw=1.0,
                     ls="--")
            lost = [r for r in rs if r["end_reason"] != "truncated"]
            if lost:
                top.plot([r["follower"] for r in lost], [r["peak"] for r in lost], ls="none", marker="X",
                         ms=11, color="k", zorder=5)
            bottom.plot(idx[1:], [r["amp_peak"] for r in rs[1:]], color=COLORS[spec], marker="o", lw=1.6)
            bottom.plot(idx[1:], [r["amp_peak_slot"] for r in rs[1:]], color=COLORS[spec], marker="s",
                        ms=4, lw=1.0, ls="--")
        top.set_title(f"({'ab'[col]}) {geometry}, slot ({slot[0]:g}, {slot[1]:g}): peak error")
        top.set_ylabel("peak error after settling (m)")
        top.set_ylim(bottom=0)
        bottom.set_yscale("log")
        bottom.axhline(1.0, color="k", lw=1.0)
        bottom.axhspan(1e-3, 1.0, color="tab:green", alpha=0.08, lw=0)
        bottom.set_title(f"({'cd'[col]}) {geometry}: amplification peak$_i$ / peak$_{{i-1}}$")
        bottom.set_ylabel("ratio to the follower ahead (-, log; green: <= 1)")
        bottom.set_xlabel("follower index i in the chain (1 follows the leader)")
        bottom.set_xticks(sorted({r["follower"] for r in records}))
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
    ratios = [r[k] for r in records for k in ("amp_peak", "amp_peak_slot") if r[k] > 0]
    lo, hi = min(0.5, 0.8 * min(ratios, default=1.0)), RATIO_CAP
    for col, geometry in enumerate(geometries):  # ratios beyond the cap: an arrow and the number
        ax = axes[1, col]
        ax.set_ylim(lo, hi)
        ticks = [v for v in (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0) if lo <= v <= hi]
        ax.set_yticks(ticks, [f"{v:g}" for v in ticks])
        ax.minorticks_off()
        for r in _rows(records, geometry=geometry):
            for key, dx in (("amp_peak", -0.08), ("amp_peak_slot", 0.08)):
                if r[key] > hi:
                    x = r["follower"] + dx
                    ax.annotate(f"{r[key]:.0f}x", xy=(x, hi), xytext=(x, hi / 1.6),
                                color=COLORS[r["controller"]], fontsize=7.5, ha="center",
                                arrowprops={"arrowstyle": "->", "color": COLORS[r["controller"]]})
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=COLORS[s], marker="o", lw=1.6, label=LABELS[s]) for s in specs]
    handles += [Line2D([], [], color="0.3", marker="o", lw=1.6, label="image error |p - p*|"),
                Line2D([], [], color="0.3", marker="s", ms=4, lw=1.0, ls="--",
                       label="slot error in the parent's frame"),
                Line2D([], [], color="k", marker="X", ms=10, ls="none", label="follower ended early")]
    axes[0, 0].legend(handles=handles, fontsize=7.5, loc="upper left", framealpha=0.95)
    fig.suptitle("String stability: chain of followers, leader does the paper maneuver")
    return _save(fig, path)


def plot_string_series(runs: dict, turn: tuple[float, float], path: Path) -> Path:
    """Each follower's image error over time, one panel per (controller, geometry)."""
    keys = list(runs)
    specs = list(dict.fromkeys(k[0] for k in keys))
    geometries = list(dict.fromkeys(k[1] for k in keys))
    fig = _figure(5.4 * len(geometries), 2.2 * len(specs) + 0.8)
    axes = fig.subplots(len(specs), len(geometries), squeeze=False, sharex=True)
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for i, spec in enumerate(specs):
        for j, geometry in enumerate(geometries):
            ax = axes[i, j]
            run = runs[(spec, geometry)]
            n = run["error"].shape[1]
            ax.axvspan(*turn, color="0.88", lw=0, zorder=0)
            for k in range(n):
                ax.plot(run["t"], run["error"][:, k], color=cmap(k / max(1, n - 1) * 0.9), lw=1.2,
                        label=f"follower {k + 1}")
            ax.set_title(f"{LABELS[spec]}, {geometry}", fontsize=9)
            ax.set_ylabel("|p - p*| (m)")
            ax.grid(True, alpha=0.3)
            ax.set_ylim(bottom=0)
    for ax in axes[-1]:
        ax.set_xlabel("time t (s); the leader turns in the shaded interval")
    axes[0, 0].legend(fontsize=7.5, loc="upper left", ncol=2, framealpha=0.95)
    fig.suptitle("Image-plane error of every follower in the chain")
    return _save(fig, path)


# ------------------------------------------------------------------------------------------ LFS
def plot_lfs(records: list[dict], path: Path) -> Path:
    """Error bound against the leader's turn rate, acceleration and eq. 26's disturbance."""
    specs = list(dict.fromkeys(r["controller"] for r in records))
    fig = _figure(15.0, 8.6)
    (a, b, c), (d, e, f) = fig.subplots(2, 3)
    for spec in specs:
        kw = {"color": COLORS[spec], "marker": "o", "ms": 4}
        dots = {"color": COLORS[spec], "s": 14, "alpha": 0.8}
        rs = sorted(_rows(records, controller=spec, family="paper"), key=lambda r: r["value"])
        a.plot([r["value"] for r in rs], [r["bound"] for r in rs], lw=1.6, label=LABELS[spec], **kw)
        a.plot([r["value"] for r in rs], [r["final"] for r in rs], lw=0.9, ls=":", **kw)
        rs = sorted(_rows(records, controller=spec, family="circle"), key=lambda r: r["value"])
        b.plot([r["value"] for r in rs], [r["steady"] for r in rs], lw=1.6, **kw)
        b.plot([r["value"] for r in rs], [r["steady_slot"] for r in rs], lw=1.0, ls="--",
               **{**kw, "marker": "s"})
        rs = sorted(_rows(records, controller=spec, family="stop_and_go"), key=lambda r: r["peak_dv_l"])
        c.plot([r["peak_dv_l"] for r in rs], [r["bound"] for r in rs], lw=1.6, **kw)
        rs = _rows(records, controller=spec, family="random")
        d.scatter([math.hypot(r["peak_dv_l"], r["peak_dw_l"]) for r in rs], [r["bound"] for r in rs], **dots)
        e.scatter([r["peak_w_l"] for r in rs], [r["bound"] for r in rs], **dots)
        rs = _rows(records, controller=spec, family="random") + _rows(records, controller=spec,
                                                                      family="stop_and_go")
        f.scatter([math.hypot(r["peak_a1"], r["peak_a2"]) for r in rs], [r["bound"] for r in rs], **dots)
    a.set_title("(a) paper maneuver: bound (solid), final error (dotted)", fontsize=10)
    a.set_xlabel(r"turn rate $\omega_l$ on [10, 15) s (rad/s; < 0: right)")
    b.set_title("(b) steady circle: image (solid) and slot (dashed) error", fontsize=10)
    b.set_xlabel(r"constant turn rate $\omega_l$ (rad/s)")
    b.set_ylabel("mean error over the last 5 s (m)")
    c.set_title("(c) stop-and-go, 1 to 0.2 m/s, period swept", fontsize=10)
    c.set_xlabel(r"leader's peak $|\dot v_l|$ (m/s$^2$, measured)")
    d.set_title("(d) random maneuvers vs acceleration", fontsize=10)
    d.set_xlabel(r"peak $\|(\dot v_l, \dot\omega_l)\|$ (m/s$^2$, rad/s$^2$ as one number)")
    e.set_title("(e) random maneuvers vs turn rate", fontsize=10)
    e.set_xlabel(r"leader's peak $|\omega_l|$ (rad/s)")
    f.set_title("(f) random + stop-and-go vs eq. 26's disturbance a", fontsize=10)
    f.set_xlabel(r"peak $\|a\| = \|(\dot v_l + v_l - s, \dot\omega_l + \omega_l)\|$ (as one number)")
    for ax in (a, c, d, e, f):
        ax.set_ylabel("bound: max image error, t >= 5 s (m)")
    for ax in (a, b, c, d, e, f):
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0)
    fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncol=len(specs), fontsize=8.5)
    fig.suptitle("Leader-to-formation stability: error bound against the leader's input "
                 "(one follower started on its slot, no noise)")
    return _save(fig, path)


# ---------------------------------------------------------------------------------- attraction
def _display_outcome(r: dict) -> str:
    if r["outcome"] == "not_converged" and r.get("reached_ref"):
        return "reached_ref"
    return r["outcome"]


def plot_attraction(records: list[dict], maneuver: str, r_min: float, r_max: float,
                    slot: tuple[float, float], path: Path) -> Path:
    """Starts coloured by outcome: image position (top) and separation vs heading error (bottom)."""
    from matplotlib.lines import Line2D

    specs = list(dict.fromkeys(r["controller"] for r in records))
    fig = _figure(3.4 * len(specs), 7.9)
    axes = fig.subplots(2, len(specs), squeeze=False)
    ring = np.linspace(0, 2 * np.pi, 200)
    used = set()
    for j, spec in enumerate(specs):
        rs = _rows(records, controller=spec, maneuver=maneuver)
        top, bottom = axes[0, j], axes[1, j]
        for outcome, (color, marker, _) in OUTCOME_STYLE.items():
            sel = [r for r in rs if _display_outcome(r) == outcome]
            if not sel:
                continue
            used.add(outcome)
            big = outcome not in ("success", "reached_ref")
            kw = {"color": color, "marker": marker, "s": 30 if big else 12, "alpha": 0.9 if big else 0.55,
                  "zorder": 3 if big else 2, "linewidths": 0}
            top.scatter([r["x1"] for r in sel], [r["x2"] for r in sel], **kw)
            bottom.scatter([r["r"] for r in sel], [r["x3"] for r in sel], **kw)
        for radius in (r_min, r_max):
            top.plot(radius * np.cos(ring), radius * np.sin(ring), color="0.4", lw=0.8)
        top.plot(*slot, marker="*", color="k", ms=12, ls="none", zorder=4)
        top.set_aspect("equal")
        counts = {o: sum(_display_outcome(r) == o for r in rs) for o in OUTCOME_STYLE}
        text = ", ".join(f"{n} {OUTCOME_STYLE[o][2].split(' (')[0]}" for o, n in counts.items() if n)
        top.set_title(f"{spec}\n{text}", fontsize=8.5)
        top.set_xlabel("start x1 (m; leader ahead > 0)")
        top.set_ylabel("start x2 (m; leader left > 0)")
        bottom.set_xlabel("start separation r = |p| (m)")
        bottom.set_ylabel("start heading error x3 (rad)")
        for radius in (r_min, r_max):
            bottom.axvline(radius, color="0.4", lw=0.8)
        bottom.set_xlim(0, r_max * 1.05)
        bottom.set_ylim(-np.pi, np.pi)
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
    handles = [Line2D([], [], color=OUTCOME_STYLE[o][0], marker=OUTCOME_STYLE[o][1], ls="none", ms=7,
                      label=OUTCOME_STYLE[o][2]) for o in OUTCOME_STYLE if o in used]
    handles.append(Line2D([], [], color="k", marker="*", ls="none", ms=11, label="slot p*"))
    handles.append(Line2D([], [], color="0.4", lw=0.8, label="r_min, r_max"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8.5)
    fig.suptitle(f"Domain of attraction: {len(rs)} random starts, leader maneuver `{maneuver}`")
    return _save(fig, path)


# --------------------------------------------------------------------------------- sensitivity
def plot_sensitivity(summary: list[dict], base_dt: float, dt_noise: float, path: Path) -> Path:
    """Steady RMS vs pixel noise, steady RMS vs dt under noise, turn peak vs dt without noise."""
    specs = list(dict.fromkeys(r["controller"] for r in summary))
    fig = _figure(14.0, 4.8)
    a, b, c = fig.subplots(1, 3)
    for spec in specs:
        hollow = spec == "fl-full"  # fl-full and fl-speed coincide after the turn: draw both
        kw = {"color": COLORS[spec], "marker": "o", "lw": 1.6, "ms": 8 if hollow else 4,
              "mfc": "none" if hollow else COLORS[spec]}
        rs = sorted(_rows(summary, controller=spec, dt=base_dt), key=lambda r: r["noise_std"])
        noisy = [r for r in rs if r["noise_std"] > 0]
        a.plot([r["noise_std"] for r in noisy], [r["rms_mean"] for r in noisy], label=LABELS[spec], **kw)
        clean = [r for r in rs if r["noise_std"] == 0 and r["rms_mean"] > 1e-6]
        for r in clean:
            a.axhline(r["rms_mean"], color=COLORS[spec], lw=1.0, ls=":")
        rs = sorted(_rows(summary, controller=spec, noise_std=dt_noise), key=lambda r: r["dt"])
        b.plot([r["dt"] for r in rs], [r["rms_mean"] for r in rs], **kw)
        rs = sorted(_rows(summary, controller=spec, noise_std=0.0), key=lambda r: r["dt"])
        c.plot([r["dt"] for r in rs], [r["peak_turn_mean"] for r in rs], **kw)
        for ax, key in ((b, dt_noise), (c, 0.0)):
            lost = [r for r in _rows(summary, controller=spec, noise_std=key) if r["ended_early"]]
            ax.plot([r["dt"] for r in lost], [0.0] * len(lost), "kX", ms=9)
    for ax in (a, b):
        ax.set_yscale("log")
        ax.set_ylabel("RMS image error, steady window (m, log)")
    a.set_xscale("log")
    a.set_title(f"(a) steady RMS vs pixel noise, dt = {base_dt:g} s", fontsize=10)
    a.set_xlabel("pixel noise std on each marker (px, log)")
    a.text(0.02, 0.98, "dotted: the same without noise", transform=a.transAxes, fontsize=7.5,
           color="0.3", va="top")
    levels = sorted({r["noise_std"] for r in summary if r["dt"] == base_dt and r["noise_std"] > 0})
    a.set_xticks(levels, [f"{v:g}" for v in levels])
    dts = sorted({r["dt"] for r in summary})
    b.set_title(f"(b) steady RMS vs control period, {dt_noise:g} px noise", fontsize=10)
    b.set_xlabel("control period dt (s, log)")
    c.set_title("(c) peak error in the turn vs control period, no noise", fontsize=10)
    c.set_xlabel("control period dt (s, log)")
    c.set_ylabel("max image error during the turn (m)")
    c.set_ylim(bottom=0)
    for ax in (b, c):
        ax.set_xscale("log")
        ax.set_xticks(dts, [f"{v:g}" for v in dts])
    for ax in (a, b, c):
        ax.minorticks_off()
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(*a.get_legend_handles_labels(), loc="outside lower center", ncol=len(specs), fontsize=8.5)
    fig.suptitle("Sensitivity: paper maneuver, start on the slot, mean over seeds "
                 "(fl-full, hollow, coincides with fl-speed after the turn)")
    return _save(fig, path)
