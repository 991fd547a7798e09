"""The side panel: the chosen follower's raw panoramic image, a legend and the formation errors."""

from __future__ import annotations

import numpy as np

from vfl_env.render import style
from vfl_env.render.draw import Canvas, blend
from vfl_env.render.views import mirror_radius
from vfl_env.sim.camera import project_ground, raw_radius_of_range
from vfl_env.sim.sensing import raw_markers

__all__ = ["draw_panel"]


def draw_panel(canvas: Canvas, renderer, world, b: int, agent: int) -> None:
    """Draw the panel of env ``b`` with follower ``agent``'s camera image."""
    lay = renderer.layout
    x0, y0, x1, y1 = lay.panel_box
    canvas.rectangle([(x0, y0), (x1, y1)], fill=style.PANEL)
    canvas.line([(x0, y0), (x0, y1)], style.GRID_MAJOR, 1.0)
    _inset(canvas, renderer, world, b, agent)
    y = _legend(canvas, renderer, lay.legend_top)
    _status(canvas, renderer, world, b, y + 6 * lay.unit)


def _parent_color(config, agent: int):
    parent = config.parents[agent]
    return style.LEADER if parent < 0 else style.follower_color(parent)


def _inset(canvas: Canvas, renderer, world, b: int, agent: int) -> None:
    c, iv, u = renderer.config, renderer.inset_view, renderer.layout.unit
    cx, cy = iv.center
    parent = c.parents[agent]
    seen_what = "leader" if parent < 0 else f"F{parent}"
    canvas.text((cx, 6 * u), f"camera view of F{agent} (raw image)", style.TEXT, 10.5, "ma")
    mirror = mirror_radius(c)
    canvas.circle(iv.center, iv.radius, fill=blend(style.MIRROR, style.PANEL, 0.25), scaled=False)
    canvas.circle(iv.center, iv.length(min(mirror, iv.extent)), fill=style.MIRROR,
                  outline=style.MIRROR_RING, width=1.0, scaled=False)
    ring = lambda r: iv.length(float(raw_radius_of_range(r * c.zeta, c.zeta, c.xi)))  # noqa: E731
    canvas.dashed_circle(iv.center, ring(c.r_max), blend(style.R_MAX, style.MIRROR, 0.8), 1.0, 5)
    canvas.dashed_circle(iv.center, ring(c.r_min), style.R_MIN, 1.0, 3)
    top = cy - iv.radius
    canvas.line([(cx, top - 3 * u), (cx, top + 9 * u)], (255, 255, 255), 2.0)  # forward tick
    canvas.text((cx + 5 * u, top + 2 * u), "fwd", (230, 232, 236), 8.5, "la")
    d = 3.5 * u
    canvas.line([(cx - d, cy), (cx + d, cy)], style.MIRROR_RING, 1.0)
    canvas.line([(cx, cy - d), (cx, cy + d)], style.MIRROR_RING, 1.0)
    slot = iv.to_pixel(_clamp(project_ground(c.zeta * c.slots[agent], c.zeta, c.xi), iv.extent))
    color = style.follower_color(agent)
    canvas.line([slot - [5 * u, 0], slot + [5 * u, 0]], color, 1.8)
    canvas.line([slot - [0, 5 * u], slot + [0, 5 * u]], color, 1.8)
    poses = world.poses[b]
    truth = raw_markers(poses[parent + 1], poses[agent + 1], c.delta, c.marker_baseline, c.zeta, c.xi)
    target = _parent_color(c, agent)
    for m in iv.to_pixel(_clamp(truth, iv.extent)):
        canvas.circle(m, 5.5, outline=blend(target, style.MIRROR, 0.45), width=1.0)
    meas = iv.to_pixel(_clamp(np.asarray(world.raw[b, agent]), iv.extent))
    if bool(world.seen[b, agent]):
        canvas.line(meas, target, 1.5)
        canvas.circle(meas[0], 3.6, fill=target, outline=(255, 255, 255), width=0.8)
        canvas.circle(meas[1], 2.4, fill=(255, 255, 255))
    else:  # dropped out this step: the follower holds its last measurement
        canvas.dashed_line(meas, (200, 200, 200), 1.0, 2)
        for m, r in zip(meas, (3.6, 2.4)):
            canvas.circle(m, r, outline=(200, 200, 200), width=1.2)
    base = cy + iv.radius + 11 * u
    canvas.text((cx - iv.radius, base), f"sees: {seen_what}", style.TEXT, 9, "lm")
    canvas.line([(cx + 10 * u, base), (cx + 20 * u, base)], color, 1.8)
    canvas.line([(cx + 15 * u, base - 5 * u), (cx + 15 * u, base + 5 * u)], color, 1.8)
    canvas.text((cx + 24 * u, base), "slot p*", style.TEXT, 9, "lm")
    notes = [] if bool(world.seen[b, agent]) else ["markers lost: held"]
    if not bool(world.alive[b, agent]):
        notes.insert(0, "episode over")
    side = 1.0 if meas[0][1] < cy else -1.0  # the half of the image away from the markers
    for k, note in enumerate(notes):
        y = cy + side * 0.5 * iv.radius + (k - (len(notes) - 1) / 2) * 12 * u
        canvas.text((cx, y), note, (240, 200, 120), 9, "mm")


def _clamp(p: np.ndarray, extent: float) -> np.ndarray:
    """Raw points pulled radially inside ``extent`` (a marker off the shown image sits on its edge)."""
    p = np.asarray(p, dtype=float)
    rho = np.linalg.norm(p, axis=-1, keepdims=True)
    return np.where(rho > extent, p * (extent / np.maximum(rho, 1e-300)), p)


def _legend(canvas: Canvas, renderer, top: float) -> float:
    """Draw the legend from ``top``; returns the y below it."""
    u, c = renderer.layout.unit, renderer.config
    x0 = renderer.layout.panel_box[0] + 12 * u
    row = 15.5 * u
    y = top
    canvas.text((x0, y), "legend", style.MUTED, 9, "lm")
    y += row
    entries = [("leader (2 markers)", "leader"), ("followers", "followers"), ("slot (target pose)", "slot"),
               ("camera", "camera"), ("r_min ring (collision)", "rmin"), ("r_max ring (sight lost)", "rmax"),
               ("line of sight", "sight"), ("leader path / trails", "trail"),
               ("seen markers / truth", "inset")]
    for text, kind in entries:
        _icon(canvas, kind, np.array([x0 + 10 * u, y]), u, c.n_followers)
        canvas.text((x0 + 26 * u, y), text, style.TEXT, 9.5, "lm")
        y += row
    return y


def _arrow(center: np.ndarray, size: float) -> np.ndarray:
    return center + size * np.array([[0.9, 0.0], [-0.5, -0.55], [-0.25, 0.0], [-0.5, 0.55]])


def _icon(canvas: Canvas, kind: str, p: np.ndarray, u: float, n: int) -> None:
    if kind == "leader":
        canvas.polygon(_arrow(p, 9 * u), fill=style.LEADER)
        canvas.circle(p, 1.6, fill=style.MARKER)
    elif kind == "followers":
        k = min(n, 3)
        for i in range(k):
            canvas.polygon(_arrow(p + [(7 * i - 3.5 * (k - 1)) * u, 0], 6 * u), fill=style.follower_color(i))
    elif kind == "slot":
        color = style.follower_color(0)
        canvas.polygon(_arrow(p, 9 * u), fill=blend(color, style.PANEL, 0.12), outline=color, width=1.2)
    elif kind == "camera":
        canvas.circle(p, 2.4, fill=style.CAMERA)
    elif kind in ("rmin", "rmax"):
        color = style.R_MIN if kind == "rmin" else style.R_MAX
        for dx in (-9, -3, 3):
            canvas.line([p + [dx * u, 0], p + [(dx + 4) * u, 0]], color, 1.5)
    elif kind == "sight":
        canvas.line([p - [9 * u, 0], p + [9 * u, 0]], style.SIGHT, 1.0)
    elif kind == "trail":
        canvas.line([p - [9 * u, 2 * u], p + [9 * u, -2 * u]], blend(style.LEADER, style.PANEL, 0.45), 2.0)
    elif kind == "inset":
        canvas.circle(p, 8 * u, fill=style.MIRROR, scaled=False)
        canvas.circle(p - [2.5 * u, 0], 2.6, fill=style.LEADER)
        canvas.circle(p + [3 * u, 0], 4, outline=blend(style.LEADER, style.MIRROR, 0.45), width=1.0)


def _status(canvas: Canvas, renderer, world, b: int, top: float) -> None:
    """Each follower's image-plane formation error ``|p - p*|``, or that its episode is over."""
    c, u = renderer.config, renderer.layout.unit
    x0 = renderer.layout.panel_box[0] + 12 * u
    rel = world.relative_states()[b]
    err = np.linalg.norm(rel[:, :2] / c.zeta - c.slots, axis=-1)
    canvas.text((x0, top), "formation error |p - p*|", style.MUTED, 9, "lm")
    rows = min(c.n_followers, max(1, int((renderer.layout.height - top - 16 * u) // (13 * u))))
    for i in range(rows):
        y = top + 14 * u * (i + 1)
        canvas.circle((x0 + 4 * u, y), 3.2, fill=style.follower_color(i))
        if bool(world.alive[b, i]):
            state = "" if bool(world.seen[b, i]) else "  (markers lost)"
            msg = f"F{i}: {err[i]:.2f}{state}"
        else:
            msg = f"F{i}: episode over"
        canvas.text((x0 + 14 * u, y), msg, style.TEXT, 9.5, "lm")
