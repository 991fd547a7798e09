"""The one switch between compiled and plain-Python hot-path code.

:func:`jit` compiles a function with numba (``njit(cache=True)``: compiled once, then cached on
disk across processes).  With numba not installed, or with the environment variable
``VFL_ENV_JIT=0`` set before ``vfl_env`` is imported, it returns the function unchanged, so the
very same code runs as plain Python (slower, same results up to floating-point rounding of the
math library).  :data:`ENABLED` says which.

Threads: with the environment variable ``VFL_ENV_THREADS=k`` (an integer in 1..numba's
``NUMBA_NUM_THREADS``, default 1, read when ``vfl_env`` is imported) and k > 1, the step kernel runs
the variant compiled by :func:`jit_parallel`, which splits the envs of a batch over k threads
(``numba.set_num_threads(k)``, for the importing thread; other threads of the process get numba's
default).  Each env's row is written by one thread and nothing is summed across rows, so the
results are bit for bit those of one thread.  :data:`THREADS` says how many; with the JIT off it is 1.
"""

from __future__ import annotations

import os

__all__ = ["ENABLED", "THREADS", "jit", "jit_helper", "jit_parallel", "prange", "threads_from_env"]

try:
    import numba
except ImportError:  # numba is a dependency, but the plain-Python path must keep working without it
    numba = None

ENABLED: bool = numba is not None and os.environ.get("VFL_ENV_JIT", "1").strip() != "0"
_THREADS_VAR = "VFL_ENV_THREADS"


def threads_from_env() -> int:
    """``$VFL_ENV_THREADS`` as an int in 1..``NUMBA_NUM_THREADS`` (1 when unset); a bad value raises
    ``ValueError`` naming the variable, its value and the range."""
    text = os.environ.get(_THREADS_VAR)
    if text is None:
        return 1
    limit = numba.config.NUMBA_NUM_THREADS if numba is not None else 1
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= limit:
        raise ValueError(f"environment variable {_THREADS_VAR} must be an integer in 1..{limit} (numba's "
                         f"NUMBA_NUM_THREADS, the cores it may use), got {text!r}")
    return value


THREADS: int = threads_from_env() if ENABLED else 1
if THREADS > 1:
    numba.set_num_threads(THREADS)
#: ``numba.prange`` (a parallel loop inside :func:`jit_parallel` code, ``range`` elsewhere), or ``range``
prange = numba.prange if ENABLED else range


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


def jit_parallel(fn):
    """As :func:`jit` with ``parallel=True``: its ``prange`` loops (also those of inlined
    :func:`jit_helper` functions) run on :data:`THREADS` threads.  Without the JIT, ``fn`` itself."""
    if ENABLED:
        return numba.njit(cache=True, error_model="numpy", parallel=True)(fn)
    return fn
