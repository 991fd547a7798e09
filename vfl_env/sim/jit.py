"""The one switch between compiled and plain-Python hot-path code.

:func:`jit` compiles a function with numba (``njit(cache=True)``: compiled once, then cached on
disk across processes).  With numba not installed, or with the environment variable
``VFL_ENV_JIT=0`` set before ``vfl_env`` is imported, it returns the function unchanged, so the
very same code runs as plain Python (slower, same results up to floating-point rounding of the
math library).  :data:`ENABLED` says which.
"""

from __future__ import annotations

import os

__all__ = ["ENABLED", "jit", "jit_helper"]

try:
    import numba
except ImportError:  # numba is a dependency, but the plain-Python path must keep working without it
    numba = None

ENABLED: bool = numba is not None and os.environ.get("VFL_ENV_JIT", "1").strip() != "0"


def jit(fn):
    """``numba.njit(cache=True, error_model="numpy")(fn)`` when :data:`ENABLED`, else ``fn`` itself.

    ``error_model="numpy"``: a float division by zero gives inf or NaN instead of raising, which
    spares a check per division (the kernel never divides by zero on purpose).
    """
    if ENABLED:
        return numba.njit(cache=True, error_model="numpy")(fn)
    return fn


def jit_helper(fn):
    """As :func:`jit`, for a helper called only from compiled code: numba builds no CPython wrapper
    for it, and inlines it into its callers at the numba IR level (``inline="always"``).

    Without the inlining each helper stays a separate function that LLVM cannot inline (numba
    links it after optimising the caller), and a call passes every array as its unpacked struct:
    at B = 1024 the step kernel took about 1.6x as long (docs/bench/PROFILE.md).  From Python,
    call ``fn.py_func`` (or, with the JIT off, ``fn``)."""
    if ENABLED:
        return numba.njit(cache=True, error_model="numpy", no_cpython_wrapper=True, inline="always")(fn)
    return fn
