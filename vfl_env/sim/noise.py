"""Counter-based random numbers, vectorised: the reference for the scalar ones of the step kernel.

Every random number of an episode is a pure function of a key and a counter (splitmix64's
finaliser, :func:`hash64`), so a batch of envs draws its numbers without any generator state and
each env's numbers are the same whether it runs alone or inside a vector env.  Where the keys
come from (the reset seed) and which counter means what is in :mod:`vfl_env.sim.kernel`.

- :func:`uniform`: one uniform in (0, 1) per hash (its top 53 bits): start draws.
- :func:`uniform_pair`: two uniforms per hash (its two 32-bit halves): dropout of both markers.
- :func:`normal_pair`: two standard normals per hash (both Box-Muller outputs): pixel noise.
- :func:`normal`: one standard normal per hash, by the 256-layer ziggurat (the algorithm of numpy's
  ``Generator.standard_normal``, with these tables): the reality gap's slip.  About 99 % of draws
  take one hash and a table look-up (no ``log``, ``sqrt`` or ``sin``, about 10x cheaper than
  Box-Muller in the kernel); the rest go on with the hashes ``mix(h)``, ``mix(mix(h))``, ...
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["hash64", "uniform", "uniform_pair", "normal_pair", "normal", "seed_key", "stream_seed",
           "ZIGGURAT"]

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


def stream_seed(seed: int | None) -> int | None:
    """The 64-bit seed whose stream an env reset with ``seed`` (any integer >= 0, or None) starts.

    Below 2**64 it is ``seed`` itself (v1's streams, unchanged).  A larger seed is never wrapped (with
    ``seed & (2**64 - 1)``, ``2**64`` would replay seed 0): the whole integer is hashed to 64 bits by
    numpy's ``SeedSequence`` (as Gymnasium's ``np_random`` takes it), so distinct big seeds give
    distinct streams unless their 64-bit hashes collide.

    >>> stream_seed(7), stream_seed(2**64 - 1) == 2**64 - 1, stream_seed(2**64) != 0
    (7, True, True)
    """
    if seed is None or int(seed) < 2**64:
        return seed
    return int(np.random.SeedSequence(int(seed)).generate_state(1, dtype=np.uint64)[0])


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


def _ziggurat_tables(n: int = 256, r: float = 3.6541528853610088, v: float = 0.00492867323399):
    """Marsaglia and Tsang's ziggurat of ``f(x) = exp(-x^2 / 2)`` in ``n`` layers of area ``v``:
    layer 0 the base strip (``[0, r]`` and the tail beyond ``r``), layer ``i >= 1`` the rectangle of
    width ``x_i`` between heights ``f(x_i)`` and ``f(x_(i-1))`` (``x_0 = 0``, ``x_(n-1) = r``), for
    52-bit magnitudes: ``w[i] = x_i / 2^52``, ``k[i] = (x_(i-1) / x_i) 2^52`` (the inner part,
    accepted at once), ``f[i] = f(x_i)``."""
    m = float(2**52)
    x = [0.0] * n
    x[n - 1] = r
    for i in range(n - 1, 1, -1):
        x[i - 1] = math.sqrt(-2.0 * math.log(math.exp(-0.5 * x[i] * x[i]) + v / x[i]))
    base = v / math.exp(-0.5 * r * r)  # the base strip's width, tail included
    w = np.array([base / m] + [x[i] / m for i in range(1, n)])
    k = np.array([int(r / base * m), 0] + [int(x[i - 1] / x[i] * m) for i in range(2, n)], dtype=np.uint64)
    f = np.array([1.0] + [math.exp(-0.5 * x[i] * x[i]) for i in range(1, n)])
    return w, k, f, r


#: ``(w, k, f, r)``: the tables of :func:`normal` (and of the step kernel's scalar form)
ZIGGURAT = _ziggurat_tables()


def _next_uniform(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h = _mix(h)
    return h, ((h >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)


def normal(keys: np.ndarray, counters: np.ndarray) -> np.ndarray:
    """One standard normal per broadcast element of keys x counters, by the ziggurat: from hash ``h``,
    the layer is its low 8 bits, the sign the next bit, the magnitude the 52 bits above; a draw
    outside a layer's inner part goes on with the uniforms of ``mix(h)``, ``mix(mix(h))``, ... (as
    numpy's ``standard_normal`` does with its generator)."""
    w, k, f, r = ZIGGURAT
    with np.errstate(over="ignore"):
        h = np.array(hash64(keys, counters), dtype=np.uint64)
        out = np.empty(h.shape)
        todo = np.ones(h.shape, dtype=bool)
        while todo.any():
            idx = (h & np.uint64(0xFF)).astype(np.intp)
            rest = h >> np.uint64(8)
            rabs = (rest >> np.uint64(1)) & np.uint64(0x000FFFFFFFFFFFFF)
            x = rabs * w[idx]
            x = np.where((rest & np.uint64(1)) == 1, -x, x)
            fast = todo & (rabs < k[idx])
            out[fast] = x[fast]
            todo &= ~fast
            for j in map(tuple, np.argwhere(todo)):  # the slow path, one draw at a time
                hj, i, xj = h[j], int(idx[j]), float(x[j])
                if i == 0:  # the tail beyond r
                    while True:
                        hj, u1 = _next_uniform(hj)
                        hj, u2 = _next_uniform(hj)
                        xx, yy = -math.log1p(-float(u1)) / r, -math.log1p(-float(u2))
                        if yy + yy > xx * xx:
                            out[j] = -(r + xx) if int(rabs[j] >> np.uint64(8)) & 1 else r + xx
                            todo[j] = False
                            break
                else:
                    hj, u = _next_uniform(hj)
                    if (f[i - 1] - f[i]) * float(u) + f[i] < math.exp(-0.5 * xj * xj):
                        out[j] = xj
                        todo[j] = False
                h[j] = _mix(hj)
        return out
