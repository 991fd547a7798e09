"""Counter-based random numbers: the sensing noise of step ``k`` is a pure function of a per-episode
key and ``k``, so a batch of envs draws its noise in one vectorised call and each env's noise is
the same whether it runs alone or inside a vector env.

The keys themselves come from each env's ``np_random`` at reset (the only source of randomness).
"""

from __future__ import annotations

import numpy as np

__all__ = ["uniform", "normal"]

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser over a uint64 array (wrap-around arithmetic)."""
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def uniform(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """Uniform numbers in the open interval (0, 1), one per broadcast element of keys x counters."""
    with np.errstate(over="ignore"):
        k = np.atleast_1d(np.asarray(keys, dtype=np.uint64))
        c = np.atleast_1d(np.asarray(counters, dtype=np.uint64))
        h = _mix(k ^ _mix(c))
    return ((h >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)


def normal(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """Standard normal numbers (Box-Muller on two independent counter streams)."""
    c = np.asarray(counters, dtype=np.uint64)
    u1 = uniform(keys, c * np.uint64(2))
    u2 = uniform(keys, c * np.uint64(2) + np.uint64(1))
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
