"""Central panoramic camera model, eqs. 1-4 of the paper (correct as printed, see ERRATA).

The camera's optical axis points up, its centre at ``q3 = 0``; the ground plane is ``q3 = -zeta``.
``xi = 0`` is a perspective camera, ``xi = 1`` a para-catadioptric one (parabolic mirror).
Image points ``p`` are calibrated (unit focal length) coordinates; all functions broadcast over
leading axes.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "project",
    "lift",
    "unwarp",
    "perspective",
    "ground_to_image",
    "image_to_ground",
    "project_ground",
    "unwarp_ground",
    "horizon_radius",
    "raw_radius_of_range",
]


def project(q: np.ndarray, xi: float) -> np.ndarray:
    """Eq. 1, ``pi_1(q) = (q1, q2) / (-q3 + xi |q|)``: a 3-D point ``(..., 3)`` to the raw image."""
    q = np.asarray(q, dtype=float)
    scale = -q[..., 2] + xi * np.linalg.norm(q, axis=-1)
    return q[..., :2] / scale[..., None]


def lift(p: np.ndarray, xi: float) -> np.ndarray:
    """Eq. 2, ``f_xi(p) = (-1 + xi^2 |p|^2) / (1 + xi sqrt(1 + (1 - xi^2) |p|^2))``.

    ``(p, f_xi(p))`` is the back-projection ray of image point ``p``; ``f_xi < 0`` for points
    below the camera.
    """
    p = np.asarray(p, dtype=float)
    rho2 = np.sum(p * p, axis=-1)
    return (-1.0 + xi**2 * rho2) / (1.0 + xi * np.sqrt(1.0 + (1.0 - xi**2) * rho2))


def unwarp(p: np.ndarray, xi: float) -> np.ndarray:
    """Eq. 3, ``pi_2(p) = p / f_xi(p)``."""
    p = np.asarray(p, dtype=float)
    return p / lift(p, xi)[..., None]


def perspective(q: np.ndarray) -> np.ndarray:
    """Eq. 3, ``pi_3(q) = (q1, q2) / (-q3)``, which equals ``-pi_2(pi_1(q))``."""
    q = np.asarray(q, dtype=float)
    return q[..., :2] / (-q[..., 2:3])


def ground_to_image(q_xy: np.ndarray, zeta: float) -> np.ndarray:
    """Eq. 4, ``pi(q) = (q1, q2) / zeta``: ground point (camera frame) to the unwarped image plane."""
    return np.asarray(q_xy, dtype=float) / zeta


def image_to_ground(p: np.ndarray, zeta: float) -> np.ndarray:
    """Inverse of eq. 4: image-plane point to ground coordinates ``zeta * p`` (camera frame)."""
    return np.asarray(p, dtype=float) * zeta


def project_ground(q_xy: np.ndarray, zeta: float, xi: float) -> np.ndarray:
    """Raw panoramic image of ground points ``(q1, q2, -zeta)`` given as ``(..., 2)``."""
    q_xy = np.asarray(q_xy, dtype=float)
    q = np.concatenate([q_xy, np.full(q_xy.shape[:-1] + (1,), -float(zeta))], axis=-1)
    return project(q, xi)


def unwarp_ground(p_raw: np.ndarray, xi: float) -> np.ndarray:
    """Raw image point to the unwarped ground image plane: ``-pi_2(p)``, i.e. ``q / zeta``."""
    return -unwarp(p_raw, xi)


def horizon_radius(xi: float) -> float:
    """Radius of the raw image of the ground's horizon (``1 / xi``; infinite for ``xi = 0``)."""
    return np.inf if xi == 0 else 1.0 / xi


def raw_radius_of_range(rho: np.ndarray | float, zeta: float, xi: float) -> np.ndarray:
    """Raw image radius of a ground point at horizontal distance ``rho`` from the camera."""
    rho = np.asarray(rho, dtype=float)
    return rho / (zeta + xi * np.sqrt(rho**2 + zeta**2))
