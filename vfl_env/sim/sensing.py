"""What a follower's camera measures of its leader.

The leader carries two ground markers: its axle (spinning point) and one ``marker_baseline``
ahead along its heading.  Each is projected into the follower's raw panoramic image (eq. 1 for a
ground point), perturbed by Gaussian pixel noise, possibly not seen (dropout: the last measurement
of that marker is held), then unwarped (``-pi_2``) to the ground image plane.  The measurement is
``(p1, p2, phi)``: the image of the leader's axle and the image orientation of the marker pair,
which equal ``(x1 / zeta, x2 / zeta, x3)`` without noise.

A noisy raw point that falls beyond the mirror's image of the ground (where unwarping diverges)
is pulled back radially to the raw radius of a ground point at ``100 r_max`` image units.
"""

from __future__ import annotations

import numpy as np

from vfl_env.sim.camera import project_ground, raw_radius_of_range, unwarp_ground
from vfl_env.sim.kinematics import camera_position

__all__ = ["markers_world", "markers_camera", "raw_markers", "corrupt", "measurement"]


def markers_world(leader_pose: np.ndarray, baseline: float) -> np.ndarray:
    """World (x, y) of the leader's two markers, ``(..., 2, 2)``: [axle, axle + baseline ahead]."""
    leader_pose = np.asarray(leader_pose, dtype=float)
    ahead = baseline * np.stack([np.cos(leader_pose[..., 2]), np.sin(leader_pose[..., 2])], -1)
    return np.stack([leader_pose[..., :2], leader_pose[..., :2] + ahead], axis=-2)


def markers_camera(
    leader_pose: np.ndarray, follower_pose: np.ndarray, delta: float, baseline: float
) -> np.ndarray:
    """The two markers in the follower's camera frame (ground coordinates, metres), ``(..., 2, 2)``."""
    follower_pose = np.asarray(follower_pose, dtype=float)
    diff = markers_world(leader_pose, baseline) - camera_position(follower_pose, delta)[..., None, :]
    c = np.cos(follower_pose[..., 2])[..., None]
    s = np.sin(follower_pose[..., 2])[..., None]
    return np.stack([c * diff[..., 0] + s * diff[..., 1], -s * diff[..., 0] + c * diff[..., 1]], -1)


def raw_markers(
    leader_pose: np.ndarray, follower_pose: np.ndarray, delta: float, baseline: float,
    zeta: float, xi: float,
) -> np.ndarray:
    """Noise-free raw panoramic image coordinates of both markers, ``(..., 2, 2)``."""
    return project_ground(markers_camera(leader_pose, follower_pose, delta, baseline), zeta, xi)


def corrupt(
    raw: np.ndarray, held: np.ndarray, noise: np.ndarray, seen: np.ndarray, noise_scale: float,
    zeta: float, xi: float, r_max: float,
) -> np.ndarray:
    """Raw marker measurements after noise and dropout.

    ``raw`` true raw points ``(..., 2, 2)``; ``held`` the previous measurements; ``noise`` standard
    normals of the same shape; ``seen`` ``(..., 2)`` bool, False where a marker drops out;
    ``noise_scale`` the noise std in calibrated raw units (``noise_std / focal_px``).
    """
    noisy = raw + noise_scale * noise
    limit = raw_radius_of_range(100.0 * r_max * zeta, zeta, xi)
    rho = np.linalg.norm(noisy, axis=-1, keepdims=True)
    noisy = np.where(rho > limit, noisy * (limit / np.maximum(rho, 1e-300)), noisy)
    return np.where(seen[..., None], noisy, held)


def measurement(raw: np.ndarray, xi: float) -> tuple[np.ndarray, np.ndarray]:
    """Unwarp raw markers ``(..., 2, 2)``: the leader's image-plane position ``(..., 2)`` and ``phi``."""
    p = unwarp_ground(raw, xi)
    pair = p[..., 1, :] - p[..., 0, :]
    return p[..., 0, :], np.arctan2(pair[..., 1], pair[..., 0])
