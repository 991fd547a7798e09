"""Metrics over one episode's time series (pure numpy), shared by ``vfl reproduce`` and ``vfl evaluate``.

Every function takes sample times ``t`` (s, increasing) and a series of the same length, e.g. the
image-plane formation error ``e = |p - p*|`` from ``info["formation_error"]``.  Windows are
half-open ``[start, end)`` unless said otherwise; ``None`` leaves a side open.

>>> import numpy as np
>>> t = np.arange(0.0, 3.0, 1.0)
>>> e = np.array([0.3, 0.1, 0.0])
>>> round(rms(t, e), 4), peak(t, e, 1.0), final(e), settling_time(t, e, threshold=0.05, after=0.0)
(0.1826, 0.1, 0.0, 1.0)
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["window", "rms", "peak", "final", "settling_time", "peak_abs", "episode_metrics",
           "separation_bearing_errors", "wrap_angle", "t_interval", "action_rate", "effort"]


def window(t: np.ndarray, start: float | None = None, end: float | None = None,
           closed: bool = False) -> np.ndarray:
    """Boolean mask of the samples with ``start <= t < end`` (``<= end`` if ``closed``)."""
    t = np.asarray(t, dtype=float)
    mask = np.ones(t.shape, dtype=bool)
    if start is not None:
        mask &= t >= start
    if end is not None:
        mask &= (t <= end) if closed else (t < end)
    return mask


def _series(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if t.shape != x.shape[:1] or t.ndim != 1:
        raise ValueError(f"t must be 1-D with one time per sample, got shapes {t.shape} and {x.shape}")
    return t, x


def rms(t: np.ndarray, e: np.ndarray, start: float | None = None, end: float | None = None) -> float:
    """Root mean square of ``e`` over the samples in ``[start, end]`` (closed: the whole run by
    default).  Samples are taken as equally spaced; NaN if the window is empty."""
    t, e = _series(t, e)
    sel = e[window(t, start, end, closed=True)]
    return float(np.sqrt(np.mean(sel**2))) if sel.size else math.nan


def peak(t: np.ndarray, e: np.ndarray, start: float | None = None, end: float | None = None) -> float:
    """Largest ``|e|`` over ``[start, end)``; NaN if the window is empty."""
    t, e = _series(t, e)
    sel = np.abs(e[window(t, start, end)])
    return float(sel.max()) if sel.size else math.nan


def final(e: np.ndarray) -> float:
    """The last sample of ``e``."""
    e = np.asarray(e, dtype=float)
    return float(e[-1]) if e.size else math.nan


def settling_time(t: np.ndarray, e: np.ndarray, threshold: float = 0.05, after: float = 0.0) -> float:
    """Time from ``after`` to the last sample at or after ``after`` with ``|e| > threshold``.

    ``0.0`` if ``|e|`` never exceeds ``threshold`` from ``after`` on; ``inf`` if it still does at
    the last sample (it has not settled within the run).
    """
    t, e = _series(t, e)
    sel = window(t, after)
    over = np.flatnonzero(sel & (np.abs(e) > threshold))
    if over.size == 0:
        return 0.0
    if over[-1] == t.size - 1:
        return math.inf
    return float(t[over[-1]] - after)


def peak_abs(x: np.ndarray) -> float:
    """Largest ``|x|`` over the whole series."""
    x = np.asarray(x, dtype=float)
    return float(np.abs(x).max()) if x.size else math.nan


def episode_metrics(
    t: np.ndarray,
    error: np.ndarray,
    velocity: np.ndarray | None = None,
    *,
    turn: tuple[float, float] | None = None,
    threshold: float = 0.05,
) -> dict[str, float]:
    """The standard summary of one run.

    ``rms_error`` and ``peak_error`` over the run, ``final_error``, and with ``turn = (t0, t1)``
    (a leader maneuver): ``peak_error_turn`` over ``[t0, t1)`` and ``settling_time`` after ``t1``
    (last time above ``threshold``, from ``t1``); with ``velocity`` ``(T, 2)`` (the follower's
    applied ``(v, w)``): ``peak_v`` and ``peak_w``.
    """
    out = {"rms_error": rms(t, error), "peak_error": peak(t, error), "final_error": final(error)}
    if turn is not None:
        out["peak_error_turn"] = peak(t, error, *turn)
        out["settling_time"] = settling_time(t, error, threshold, after=turn[1])
    if velocity is not None:
        velocity = np.asarray(velocity, dtype=float)
        out["peak_v"] = peak_abs(velocity[:, 0])
        out["peak_w"] = peak_abs(velocity[:, 1])
    return out


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)``."""
    return (np.asarray(x, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def separation_bearing_errors(relative_state: np.ndarray, slot: np.ndarray, zeta: float = 1.0
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Controller 1's objective: the separation error ``|r - r*|`` (image plane) and the wrapped
    bearing error ``psi - psi*`` (rad) from the exact relative states ``(..., 3)`` (x1, x2, x3 in
    metres), with ``psi = atan2(x2, x1) - x3`` (the follower's bearing in the leader's frame,
    ``docs/errata.md``) and the slot's ``(r*, psi*) = (|p*|, atan2(p2*, p1*))`` (at x3 = 0).

    >>> sep, brg = separation_bearing_errors(np.array([[1.0, 1.0, 0.5]]), np.array([1.0, 1.0]))
    >>> float(sep[0]), round(float(brg[0]), 4)
    (0.0, -0.5)
    """
    rel = np.asarray(relative_state, dtype=float)
    slot = np.asarray(slot, dtype=float)
    p = rel[..., :2] / zeta
    sep = np.abs(np.hypot(p[..., 0], p[..., 1]) - np.hypot(slot[..., 0], slot[..., 1]))
    psi = np.arctan2(rel[..., 1], rel[..., 0]) - rel[..., 2]
    return sep, wrap_angle(psi - np.arctan2(slot[..., 1], slot[..., 0]))


def effort(actions: np.ndarray) -> float:
    """Mean of ``|a|^2`` over the steps of ``(T, 2)`` normalised actions (the reward's effort term)."""
    a = np.asarray(actions, dtype=float)
    return float(np.mean(np.sum(a * a, axis=-1))) if len(a) else math.nan


def action_rate(actions: np.ndarray, dt: float) -> float:
    """RMS of ``|a_k - a_{k-1}| / dt`` (1/s) over ``(T, 2)`` actions: how much the commands chatter.

    >>> action_rate(np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.0]]), 0.05)
    1.4142135623730951
    """
    a = np.asarray(actions, dtype=float)
    if len(a) < 2:
        return math.nan
    return float(np.sqrt(np.mean(np.sum(np.diff(a, axis=0) ** 2, axis=-1)))) / dt


def t_interval(values, level: float = 0.95) -> tuple[float, float, float]:
    """``(mean, low, high)``: Student-t confidence interval of the mean of ``values`` (one per
    seed); ``low = high = NaN`` with fewer than two finite values, all ``inf`` if any is ``inf``.

    >>> m, lo, hi = t_interval([1.0, 2.0, 3.0])
    >>> m, round(lo, 4), round(hi, 4)
    (2.0, -0.4841, 4.4841)
    """
    # the Student-t quantile scipy.stats.t.ppf returns (its _ppf), without importing scipy.stats (0.7 s)
    from scipy.special import stdtrit

    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    x = np.asarray(values, dtype=float)
    if np.any(np.isinf(x)):
        return math.inf, math.inf, math.inf
    x = x[~np.isnan(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan, math.nan
    half = float(stdtrit(x.size - 1, 0.5 + level / 2) * x.std(ddof=1) / math.sqrt(x.size))
    return mean, mean - half, mean + half
