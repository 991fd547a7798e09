"""Unicycle kinematics and the relative (image-plane) kinematics of the paper, corrected.

Conventions (see ``docs/errata.md``): a world pose is ``(x, y, theta)`` of a robot's axle
(its spinning point).  A follower's camera sits ``delta`` ahead of its axle along its heading.  The
relative state ``x = (x1, x2, x3)`` is the leader's axle expressed in the follower's *camera* frame
(metres, with ``zeta = 1`` these are the image-plane coordinates of eq. 19) and ``x3 = th_l - th_f``
wrapped to ``[-pi, pi)``.  ``u = (v_f, w_f)`` are the follower's inputs, ``d = (v_l, w_l)`` the
leader's.  Every function broadcasts over leading axes: poses are ``(..., 3)``.

The corrected eq. 19 (the printed one has the wrong sign on the ``w_f`` column of rows 1-2)::

    x1' = -v_f + x2 w_f            + v_l cos x3
    x2' =      - (x1 + delta) w_f  + v_l sin x3
    x3' =      - w_f               + w_l
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "wrap_angle",
    "unicycle_step",
    "camera_position",
    "relative_state",
    "follower_pose_from_relative",
    "input_matrix",
    "disturbance_matrix",
    "relative_dynamics",
]


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap an angle (radians) to ``[-pi, pi)``."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def unicycle_step(pose: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """Exact pose after holding ``(v, w)`` for ``dt`` seconds (zero-order hold, not Euler).

    The robot moves on an arc of radius ``v / w``; its chord has length ``v dt sinc(w dt / 2)`` and
    points along ``theta + w dt / 2``, which is also exact (and finite) in the limit ``w -> 0``.
    The returned heading is wrapped to ``[-pi, pi)``.
    """
    pose = np.asarray(pose, dtype=float)
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
    mid = pose[..., 2] + half
    out = np.empty(np.broadcast_shapes(pose.shape, v.shape + (3,), w.shape + (3,)))
    out[..., 0] = pose[..., 0] + chord * np.cos(mid)
    out[..., 1] = pose[..., 1] + chord * np.sin(mid)
    out[..., 2] = wrap_angle(pose[..., 2] + w * dt)
    return out


def camera_position(pose: np.ndarray, delta: float) -> np.ndarray:
    """World (x, y) of the camera mounted ``delta`` ahead of the axle of ``pose``."""
    pose = np.asarray(pose, dtype=float)
    return pose[..., :2] + delta * np.stack([np.cos(pose[..., 2]), np.sin(pose[..., 2])], axis=-1)


def relative_state(leader_pose: np.ndarray, follower_pose: np.ndarray, delta: float) -> np.ndarray:
    """The exact relative state ``(x1, x2, x3)`` of eq. 19 from two world poses.

    ``(x1, x2)`` is the leader's axle in the follower's camera frame (metres) and
    ``x3 = wrap(th_l - th_f)``.
    """
    leader_pose = np.asarray(leader_pose, dtype=float)
    follower_pose = np.asarray(follower_pose, dtype=float)
    diff = leader_pose[..., :2] - camera_position(follower_pose, delta)
    c, s = np.cos(follower_pose[..., 2]), np.sin(follower_pose[..., 2])
    out = np.empty(np.broadcast_shapes(leader_pose.shape, follower_pose.shape))
    out[..., 0] = c * diff[..., 0] + s * diff[..., 1]
    out[..., 1] = -s * diff[..., 0] + c * diff[..., 1]
    out[..., 2] = wrap_angle(leader_pose[..., 2] - follower_pose[..., 2])
    return out


def follower_pose_from_relative(
    leader_pose: np.ndarray, rel: np.ndarray, delta: float
) -> np.ndarray:
    """Inverse of :func:`relative_state`: the follower pose that sees ``leader_pose`` at ``rel``."""
    leader_pose = np.asarray(leader_pose, dtype=float)
    rel = np.asarray(rel, dtype=float)
    th_f = wrap_angle(leader_pose[..., 2] - rel[..., 2])
    c, s = np.cos(th_f), np.sin(th_f)
    out = np.empty(np.broadcast_shapes(leader_pose.shape, rel.shape))
    # camera = leader - R(th_f) (x1, x2); axle = camera - delta (cos, sin)
    out[..., 0] = leader_pose[..., 0] - (c * rel[..., 0] - s * rel[..., 1]) - delta * c
    out[..., 1] = leader_pose[..., 1] - (s * rel[..., 0] + c * rel[..., 1]) - delta * s
    out[..., 2] = th_f
    return out


def input_matrix(x: np.ndarray, delta: float) -> np.ndarray:
    """``f(x)`` of the corrected eq. 19, ``(..., 3, 2)``: ``[[-1, x2], [0, -(x1 + delta)], [0, -1]]``."""
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.shape[:-1] + (3, 2))
    out[..., 0, 0] = -1.0
    out[..., 0, 1] = x[..., 1]
    out[..., 1, 1] = -(x[..., 0] + delta)
    out[..., 2, 1] = -1.0
    return out


def disturbance_matrix(x: np.ndarray) -> np.ndarray:
    """``g(x)`` of eq. 19, shape ``(..., 3, 2)``: ``[[cos x3, 0], [sin x3, 0], [0, 1]]``."""
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.shape[:-1] + (3, 2))
    out[..., 0, 0] = np.cos(x[..., 2])
    out[..., 1, 0] = np.sin(x[..., 2])
    out[..., 2, 1] = 1.0
    return out


def relative_dynamics(x: np.ndarray, u: np.ndarray, d: np.ndarray, delta: float) -> np.ndarray:
    """Time derivative of the relative state, the corrected eq. 19: ``x' = f(x) u + g(x) d``."""
    u = np.asarray(u, dtype=float)
    d = np.asarray(d, dtype=float)
    return np.einsum("...ij,...j->...i", input_matrix(x, delta), u) + np.einsum(
        "...ij,...j->...i", disturbance_matrix(x), d
    )
