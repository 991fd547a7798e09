"""Image-based separation and bearing (Sec. IV-A), with the bearing of ``docs/errata.md``.

The paper's printed bearing ``x3 + atan2(x2, x1)`` is not globally linearising on the corrected
kinematics (its decoupling matrix has ``det = (delta + 2 x1) / r``, singular on ``x1 = -delta/2``).
This module uses the ERRATA output instead::

    y = h(x) = (r, psi, x3),   r = sqrt(x1^2 + x2^2),   psi = wrap(atan2(x2, x1) - x3)

``psi`` is the follower's bearing seen in the leader's frame.  Along the corrected eq. 19,
``y' = D_x h(x) f(x) u + D_x h(x) g(x) d`` with first two rows ``F u + G d`` and third row
``-w_f + w_l``; ``det F = delta / r``, so ``u = F^-1 (u~ - G d)`` gives ``(r, psi)' = u~``
whenever ``delta != 0``.  All functions broadcast over leading axes.
:func:`linearizing_input_unchecked` is that input's implementation without the checks, for a
controller that validates its batch once per call (:func:`check_separation` is the ``r > 0`` check).
"""

from __future__ import annotations

import numpy as np

from vfl_env.sim.kinematics import wrap_angle

__all__ = [
    "separation_bearing",
    "separation_bearing_inverse",
    "decoupling_matrices",
    "linearizing_input",
    "linearizing_input_unchecked",
    "check_separation",
    "internal_dynamics",
]


def separation_bearing(x: np.ndarray) -> np.ndarray:
    """``y = h(x) = (r, psi, x3)``, ``r = sqrt(x1^2 + x2^2)``, ``psi = wrap(atan2(x2, x1) - x3)``.

    ERRATA, "Separation and bearing" (replaces the printed ``h`` of Sec. IV-A).  ``x`` has shape
    ``(..., 3)``; so has the result.  ``psi`` is wrapped to ``[-pi, pi)``; ``y3 = x3`` unchanged.
    At ``r = 0`` (outside the domain ``X``) ``psi = wrap(-x3)`` by numpy's ``atan2(0, 0) = 0``.
    """
    x = np.asarray(x, dtype=float)
    y = np.empty(x.shape)
    y[..., 0] = np.hypot(x[..., 0], x[..., 1])
    y[..., 1] = wrap_angle(np.arctan2(x[..., 1], x[..., 0]) - x[..., 2])
    y[..., 2] = x[..., 2]
    return y


def separation_bearing_inverse(y: np.ndarray) -> np.ndarray:
    """``x = h^-1(y) = (y1 cos(y2 + y3), y1 sin(y2 + y3), y3)`` (ERRATA), shape ``(..., 3)``."""
    y = np.asarray(y, dtype=float)
    angle = y[..., 1] + y[..., 2]
    x = np.empty(y.shape)
    x[..., 0] = y[..., 0] * np.cos(angle)
    x[..., 1] = y[..., 0] * np.sin(angle)
    x[..., 2] = y[..., 2]
    return x


def check_separation(r: np.ndarray) -> np.ndarray:
    """``r`` (the separations ``hypot(x1, x2)``), or ``ValueError`` if any is 0 (outside ``X``)."""
    if np.any(r == 0.0):
        raise ValueError(
            "x1^2 + x2^2 must be > 0: the leader's axle is at the follower's camera, outside the "
            "domain X where separation and bearing are defined"
        )
    return r


def _separation(x: np.ndarray) -> np.ndarray:
    return check_separation(np.hypot(x[..., 0], x[..., 1]))


def _g_column(x1, x2, c, s, r):
    """The first column of ``G`` (its second is ``(0, -1)``): ``(x1 c + x2 s) / r``,
    ``(x1 s - x2 c) / r^2`` with ``c, s = cos x3, sin x3``."""
    return (x1 * c + x2 * s) / r, (x1 * s - x2 * c) / r**2


def decoupling_matrices(x: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """``(F, G)``, the first two rows of ``D_x h(x) f(x)`` and ``D_x h(x) g(x)`` (ERRATA)::

        F = [[-x1/r,            -delta x2/r  ],
             [ x2/r^2,          -delta x1/r^2]]          det F = delta / r
        G = [[(x1 cos x3 + x2 sin x3)/r,     0],
             [(x1 sin x3 - x2 cos x3)/r^2,  -1]]

    so that ``(r, psi)' = F u + G d`` along the corrected eq. 19 (the third rows are ``[0, -1]``
    and ``[0, 1]``: ``x3' = -w_f + w_l``).  Shapes ``(..., 2, 2)``.  Raises ``ValueError`` if
    ``r = 0`` anywhere.
    """
    x = np.asarray(x, dtype=float)
    r = _separation(x)
    x1, x2, x3 = x[..., 0], x[..., 1], x[..., 2]
    c, s = np.cos(x3), np.sin(x3)
    F = np.empty(x.shape[:-1] + (2, 2))
    F[..., 0, 0] = -x1 / r
    F[..., 0, 1] = -delta * x2 / r
    F[..., 1, 0] = x2 / r**2
    F[..., 1, 1] = -delta * x1 / r**2
    G = np.zeros(x.shape[:-1] + (2, 2))
    G[..., 0, 0], G[..., 1, 0] = _g_column(x1, x2, c, s, r)
    G[..., 1, 1] = -1.0
    return F, G


def linearizing_input(
    x: np.ndarray, u_tilde: np.ndarray, d: np.ndarray | None, delta: float
) -> np.ndarray:
    """The feedback-linearising input ``u = F^-1 (u~ - G d)`` of Sec. IV-A (ERRATA's ``F``, ``G``).

    In closed form ``F^-1 = [[-x1/r, x2], [-x2/(delta r), -x1/delta]]``.  With ``d`` the true
    leader velocity, ``(r, psi)' = u~`` (eq. 22); ``d = None`` drops the feed-forward term
    (``u = F^-1 u~``, the leader-to-formation-stable variant of eq. 24).  ``x`` is ``(..., 3)``,
    ``u_tilde`` and ``d`` are ``(..., 2)``; the result ``(v_f, w_f)`` is ``(..., 2)``.

    Raises ``ValueError`` for ``delta = 0`` (``F`` is singular: the camera is on the spinning
    point and the bearing cannot be steered independently) and for ``r = 0``.
    """
    if not np.isfinite(delta) or delta == 0.0:
        raise ValueError(
            f"delta = {delta!r}: feedback linearization needs the camera off the spinning point "
            "(delta != 0); det F = delta / r vanishes at delta = 0"
        )
    x = np.asarray(x, dtype=float)
    r = _separation(x)
    d = None if d is None else np.asarray(d, dtype=float)
    return linearizing_input_unchecked(x, r, np.asarray(u_tilde, dtype=float), d, delta)


def linearizing_input_unchecked(
    x: np.ndarray, r: np.ndarray, u_tilde: np.ndarray, d: np.ndarray | None, delta: float
) -> np.ndarray:
    """:func:`linearizing_input` without its checks: the implementation it calls, for a caller that
    has validated its inputs once (a controller's hot path).

    The caller guarantees float arrays ``x`` ``(..., 3)``, ``u_tilde`` and ``d`` (or None)
    ``(..., 2)``, the separations ``r = hypot(x1, x2)`` ``(...)`` (e.g. ``separation_bearing(x)[...,
    0]``), all > 0, and ``delta`` finite and nonzero.  ``G d`` is formed from ``G``'s columns
    (the first as in :func:`decoupling_matrices`, the second ``(0, -1)``) and ``F`` is not built.
    """
    x1, x2 = x[..., 0], x[..., 1]
    w0, w1 = u_tilde[..., 0], u_tilde[..., 1]
    if d is not None:
        g0, g1 = _g_column(x1, x2, np.cos(x[..., 2]), np.sin(x[..., 2]), r)
        w0 = w0 - g0 * d[..., 0]
        w1 = w1 - (g1 * d[..., 0] - d[..., 1])
    v_f = -x1 / r * w0 + x2 * w1
    w_f = -x2 / (delta * r) * w0 - x1 / delta * w1
    return np.stack([v_f, w_f], axis=-1)


def internal_dynamics(
    y: np.ndarray, u_tilde: np.ndarray, d: np.ndarray, delta: float
) -> np.ndarray:
    """``y3'`` under ``u = F^-1 (u~ - G d)`` (ERRATA, replacing the third row of eq. 21)::

        y3' = sin(y2+y3)/delta u~1 + y1 cos(y2+y3)/delta u~2
              - sin(y3)/delta v_l + (1 + y1 cos(y2+y3)/delta) w_l

    ``y`` is ``(..., 3)``, ``u_tilde`` and ``d = (v_l, w_l)`` are ``(..., 2)``; returns ``(...)``.
    Linearised at ``u~ = 0``, ``w_l = 0``: ``y3' = -(v_l/delta) y3``, stable iff ``v_l delta > 0``.
    Raises ``ValueError`` for ``delta = 0``.
    """
    if not np.isfinite(delta) or delta == 0.0:
        raise ValueError(f"delta = {delta!r}: the internal dynamics are undefined for delta = 0")
    y = np.asarray(y, dtype=float)
    u_tilde = np.asarray(u_tilde, dtype=float)
    d = np.asarray(d, dtype=float)
    angle = y[..., 1] + y[..., 2]
    rc = y[..., 0] * np.cos(angle) / delta
    return (
        np.sin(angle) / delta * u_tilde[..., 0]
        + rc * u_tilde[..., 1]
        - np.sin(y[..., 2]) / delta * d[..., 0]
        + (1.0 + rc) * d[..., 1]
    )
