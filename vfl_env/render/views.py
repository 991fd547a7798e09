"""Pixel transforms and frame layout of the renderer (pure numpy, no drawing library).

A frame is split into the top-down *world view* (left) and a side *panel* (right) holding the
follower's raw panoramic image (the *inset*), a legend and a status list.  Both transforms map to
pixel coordinates ``(column, row)`` of the final frame, so a test can find what was drawn where.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vfl_env.sim.camera import raw_radius_of_range
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.kinematics import follower_pose_from_relative

__all__ = ["Layout", "make_layout", "WorldView", "InsetView", "inset_extent", "mirror_radius",
           "base_scale", "slot_poses"]


@dataclass(frozen=True)
class Layout:
    """Where each part of a ``width`` x ``height`` frame goes (pixel boxes are ``x0, y0, x1, y1``)."""

    width: int
    height: int
    world_box: tuple[int, int, int, int]
    panel_box: tuple[int, int, int, int]
    inset_center: tuple[float, float]
    inset_radius: float
    legend_top: float
    unit: float
    """Pixels per 'design pixel' (1 at 640 x 480): line widths and font sizes scale with it."""


def make_layout(width: int, height: int) -> Layout:
    """The layout of a frame; ``width`` and ``height`` are integers >= 160."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 160:
            raise ValueError(f"render {name} must be an integer >= 160 pixels, got {value!r}")
    width, height = int(width), int(height)
    unit = min(width / 640.0, height / 480.0)
    panel_w = int(round(200 * unit))
    world_box = (0, 0, width - panel_w, height)
    panel_box = (width - panel_w, 0, width, height)
    radius = 0.5 * panel_w - 12 * unit
    inset_center = (panel_box[0] + 0.5 * panel_w, 22 * unit + radius)
    return Layout(width, height, world_box, panel_box, inset_center, radius,
                  inset_center[1] + radius + 30 * unit, unit)


@dataclass(frozen=True)
class WorldView:
    """World metres -> frame pixels: world point ``center`` sits at the middle of ``box``, ``scale``
    pixels per metre, world +y up (rows grow downwards)."""

    box: tuple[int, int, int, int]
    center: tuple[float, float]
    scale: float

    @property
    def pixel_center(self) -> np.ndarray:
        return np.array([(self.box[0] + self.box[2]) / 2.0, (self.box[1] + self.box[3]) / 2.0])

    def to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """World ``(..., 2)`` (metres) to pixel ``(..., 2)`` (column, row)."""
        xy = np.asarray(xy, dtype=float)
        c = self.pixel_center
        return np.stack([c[0] + self.scale * (xy[..., 0] - self.center[0]),
                         c[1] - self.scale * (xy[..., 1] - self.center[1])], axis=-1)

    def to_world(self, px: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_pixel`."""
        px = np.asarray(px, dtype=float)
        c = self.pixel_center
        return np.stack([self.center[0] + (px[..., 0] - c[0]) / self.scale,
                         self.center[1] - (px[..., 1] - c[1]) / self.scale], axis=-1)

    def world_bounds(self) -> tuple[float, float, float, float]:
        """Visible world ``(x_min, y_min, x_max, y_max)``."""
        lo = self.to_world(np.array([self.box[0], self.box[3]]))
        hi = self.to_world(np.array([self.box[2], self.box[1]]))
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


@dataclass(frozen=True)
class InsetView:
    """Raw panoramic image coordinates (calibrated) -> frame pixels.

    The camera's forward axis (``x1``, raw ``u``) points up and its left (``x2``, raw ``v``) points
    left, as on a map seen from above; raw radius ``extent`` lands ``radius`` pixels from ``center``.
    """

    center: tuple[float, float]
    radius: float
    extent: float

    def to_pixel(self, p: np.ndarray) -> np.ndarray:
        """Raw image points ``(..., 2)`` to pixels ``(..., 2)`` (column, row)."""
        p = np.asarray(p, dtype=float)
        s = self.radius / self.extent
        return np.stack([self.center[0] - s * p[..., 1], self.center[1] - s * p[..., 0]], axis=-1)

    def length(self, r: float) -> float:
        """Pixels of a raw image distance ``r``."""
        return float(r) * self.radius / self.extent


def mirror_radius(config: WorldConfig) -> float:
    """Raw radius of the mirror's image of the ground, as sensing clips it (``100 r_max`` away)."""
    return float(raw_radius_of_range(100.0 * config.r_max * config.zeta, config.zeta, config.xi))


def inset_extent(config: WorldConfig) -> float:
    """Raw radius shown by the inset: the whole mirror when it is not much wider than the r_max ring
    (``xi`` near 1), else 1.25 times the r_max ring (a near-perspective camera)."""
    ring = float(raw_radius_of_range(config.r_max * config.zeta, config.zeta, config.xi))
    mirror = mirror_radius(config)
    return 1.04 * mirror if mirror <= 1.6 * ring else 1.25 * ring


def slot_poses(config: WorldConfig, poses: np.ndarray) -> np.ndarray:
    """Target pose of each follower ``(N, 3)``: where it would sit if its parent (from ``poses``,
    ``(N + 1, 3)``, index 0 the leader) appeared exactly at its slot ``(x1*, x2*)`` with ``x3 = 0``."""
    poses = np.asarray(poses, dtype=float)
    parents = poses[np.asarray(config.parents) + 1]
    rel = np.concatenate([config.zeta * config.slots, np.zeros((config.n_followers, 1))], axis=-1)
    return follower_pose_from_relative(parents, rel, config.delta)


def base_scale(config: WorldConfig, layout: Layout, min_span: float = 6.0, margin: float = 1.2) -> float:
    """Pixels per metre that fit the formation on its slots (any heading) with ``margin`` metres
    around it, and show at least ``min_span`` metres."""
    poses = np.zeros((config.n_followers + 1, 3))
    for i in config.order:  # on-slot formation behind a leader at the origin
        poses[i + 1] = slot_poses(config, poses)[i]
    xy = poses[:, :2]
    span = float(np.max(np.linalg.norm(xy[:, None] - xy[None], axis=-1))) + 2 * margin
    box = layout.world_box
    return min(box[2] - box[0], box[3] - box[1]) / max(span, min_span)
