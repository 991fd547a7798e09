"""The navigation function of Sec. IV-A on the (separation, bearing) output ``z = (z1, z2)``.

::

    phi(z) = sigma(chi(z)),   sigma(c) = c / (1 + c),
    chi(z) = k1 (z1 - z1*)^2 / ((r_max - z1)(z1 - r_min)) + k2 (1 - cos(z2 - z2*))

(the paper's display before eq. 23, after Cowan et al. 2002, App. I).  ``phi`` is 0 only at ``z*``,
lies in ``[0, 1)`` on the open annulus ``r_min < z1 < r_max`` and tends to 1 at its boundary;
the controller is ``u~ = -grad phi`` (eq. 23).  ``z2`` is an angle (``phi`` is ``2 pi``-periodic
in it; the bearing is ERRATA's ``psi``).

Outside the open interval ``(r_min, r_max)`` the formula is not a navigation function (``chi``
changes sign), so both functions here raise ``ValueError`` naming ``z1`` if any ``z1`` is not
strictly inside; the caller (env or controller) decides what to do at or past the boundary, where
the limit of ``phi`` is 1.  All functions broadcast over leading axes: ``z`` is ``(..., 2)``.
:func:`navigation_gradient_unchecked` is the gradient's implementation without those checks, for a
controller that validates its batch once per call.
"""

from __future__ import annotations

import numpy as np

__all__ = ["navigation_function", "navigation_gradient", "navigation_gradient_unchecked"]


def _check(
    z: np.ndarray, z_star: np.ndarray, r_min: float, r_max: float, k1: float, k2: float
) -> tuple[np.ndarray, np.ndarray]:
    if not (np.isfinite(r_min) and np.isfinite(r_max) and 0.0 < r_min < r_max):
        raise ValueError(f"need 0 < r_min < r_max, got r_min = {r_min!r}, r_max = {r_max!r}")
    if not (k1 > 0.0 and k2 > 0.0 and np.isfinite(k1) and np.isfinite(k2)):
        raise ValueError(f"need k1 > 0 and k2 > 0, got k1 = {k1!r}, k2 = {k2!r}")
    z = np.asarray(z, dtype=float)
    z_star = np.asarray(z_star, dtype=float)
    if z.shape[-1:] != (2,) or z_star.shape[-1:] != (2,):
        raise ValueError(f"z and z_star must have shape (..., 2), got {z.shape} and {z_star.shape}")
    for name, val in (("z1", z[..., 0]), ("z_star[0]", z_star[..., 0])):
        bad = ~((val > r_min) & (val < r_max))
        if np.any(bad):
            raise ValueError(
                f"{name} = {float(np.ravel(val[bad])[0])!r} (and {int(bad.sum()) - 1} more) is not "
                f"strictly inside (r_min, r_max) = ({r_min}, {r_max}), where the navigation "
                "function is defined"
            )
    if not np.all(np.isfinite(z[..., 1])) or not np.all(np.isfinite(z_star[..., 1])):
        raise ValueError("the bearings z2 and z_star[1] must be finite")
    z, z_star = np.broadcast_arrays(z, z_star)
    return z, z_star


def _chi(z, z_star, r_min, r_max, k1, k2):
    a = z[..., 0] - z_star[..., 0]
    den = (r_max - z[..., 0]) * (z[..., 0] - r_min)
    return k1 * a**2 / den + k2 * (1.0 - np.cos(z[..., 1] - z_star[..., 1])), a, den


def navigation_function(
    z: np.ndarray, z_star: np.ndarray, r_min: float, r_max: float, k1: float, k2: float
) -> np.ndarray:
    """``phi(z) = sigma(k1 (z1 - z1*)^2 / ((r_max - z1)(z1 - r_min)) + k2 (1 - cos(z2 - z2*)))``.

    ``sigma(c) = c / (1 + c)``.  ``z``, ``z_star`` are ``(..., 2)`` (separation, bearing); returns
    ``(...)`` in ``[0, 1)``.  Raises ``ValueError`` unless ``0 < r_min < r_max``, ``k1, k2 > 0``
    and every ``z1`` and ``z1*`` lies strictly inside ``(r_min, r_max)``.
    """
    z, z_star = _check(z, z_star, r_min, r_max, k1, k2)
    chi = _chi(z, z_star, r_min, r_max, k1, k2)[0]
    return chi / (1.0 + chi)


def navigation_gradient(
    z: np.ndarray, z_star: np.ndarray, r_min: float, r_max: float, k1: float, k2: float
) -> np.ndarray:
    """Analytic ``grad phi(z)``, shape ``(..., 2)``; the controller of eq. 23 is ``u~ = -grad phi``.

    With ``a = z1 - z1*``, ``D = (r_max - z1)(z1 - r_min)``, ``D' = r_max + r_min - 2 z1``::

        d phi / d z1 = k1 (2 a D - a^2 D') / D^2 / (1 + chi)^2
        d phi / d z2 = k2 sin(z2 - z2*)          / (1 + chi)^2

    Its zeros are the minimum ``z*``, where the Hessian is ``diag(2 k1 / D(z1*), k2)``, and the
    saddle ``(z1*, z2* + pi)`` that every navigation function on an annulus must have.  Because
    ``sigma`` saturates, the gradient stays bounded as ``z1`` approaches the boundary (for
    ``z2 = z2*`` it tends to ``|D'| / (k1 a^2)`` there): the barrier is in the value of ``phi``,
    which decreases along ``-grad phi`` and so never reaches 1.  Same ``ValueError`` as
    :func:`navigation_function`.
    """
    z, z_star = _check(z, z_star, r_min, r_max, k1, k2)
    return navigation_gradient_unchecked(z, z_star, r_min, r_max, k1, k2)


def navigation_gradient_unchecked(
    z: np.ndarray, z_star: np.ndarray, r_min: float, r_max: float, k1: float, k2: float
) -> np.ndarray:
    """:func:`navigation_gradient` without its checks: the implementation it calls, for a caller
    that has validated its inputs once (a controller's hot path).

    The caller guarantees what :func:`navigation_gradient` checks: float arrays ``z``, ``z_star``
    of the same shape ``(..., 2)``, every ``z1`` and ``z1*`` strictly inside ``(r_min, r_max)``,
    finite bearings, ``0 < r_min < r_max`` and ``k1, k2 > 0``.  Outside that the result is
    meaningless (not an error).
    """
    chi, a, den = _chi(z, z_star, r_min, r_max, k1, k2)
    dden = r_max + r_min - 2.0 * z[..., 0]
    scale = 1.0 / (1.0 + chi) ** 2
    grad = np.empty(z.shape)
    grad[..., 0] = scale * k1 * (2.0 * a * den - a**2 * dden) / den**2
    grad[..., 1] = scale * k2 * np.sin(z[..., 1] - z_star[..., 1])
    return grad
