"""Counter-based random numbers, vectorised: the reference for the scalar ones of the step kernel.

Every random number of an episode is a pure function of a key and a counter (splitmix64's
finaliser, :func:`hash64`), so a batch of envs draws its numbers without any generator state and
each env's numbers are the same whether it runs alone or inside a vector env.  Where the keys
come from (the reset seed) and which counter means what is in :mod:`vfl_env.sim.kernel`.

- :func:`uniform`: one uniform in (0, 1) per hash (its top 53 bits): start draws.
- :func:`uniform_pair`: two uniforms per hash (its two 32-bit halves): dropout of both markers.
- :func:`normal_pair`: two standard normals per hash (both Box-Muller outputs): pixel noise.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hash64", "uniform", "uniform_pair", "normal_pair", "seed_key"]

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser over a uint64 array (wrap-around arithmetic)."""
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


def hash64(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """uint64 hashes ``mix(key ^ mix(counter))``, one per broadcast element of keys x counters."""
    with np.errstate(over="ignore"):
        k = np.asarray(keys, dtype=np.uint64)
        c = np.asarray(counters).astype(np.uint64)
        return _mix(k ^ _mix(c))


_SALT = np.uint64(0x5851F42D4C957F2D)


def seed_key(seed: int | np.ndarray) -> np.ndarray:
    """The stream key of an env reset with ``seed`` (an integer >= 0): ``mix(seed ^ SALT)``.

    The salt keeps ``hash64(seed_key(s), e)`` (episode ``e`` of seed ``s``) from being symmetric in
    ``s`` and ``e``: with ``mix(seed)`` episode 1 of seed 0 would be episode 0 of seed 1.
    """
    with np.errstate(over="ignore"):
        return _mix(np.asarray(seed).astype(np.uint64) ^ _SALT)


def uniform(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """Uniform numbers in the open interval (0, 1), one per broadcast element of keys x counters."""
    h = hash64(keys, counters)
    return ((h >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)


def uniform_pair(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """Two uniforms in (0, 1) per hash, ``(..., 2)``: from its high and its low 32 bits."""
    h = hash64(keys, counters)
    hi = (h >> np.uint64(32)).astype(np.float64)
    lo = (h & np.uint64(0xFFFFFFFF)).astype(np.float64)
    return (np.stack([hi, lo], axis=-1) + 0.5) * (1.0 / 4294967296.0)


def normal_pair(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """Two independent standard normals per hash, ``(..., 2)``: Box-Muller's cosine and sine outputs."""
    u = uniform_pair(keys, counters)
    r = np.sqrt(-2.0 * np.log(u[..., 0]))
    angle = 2.0 * np.pi * u[..., 1]
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=-1)
