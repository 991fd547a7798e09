"""Input checks shared by every env kind: seeds, reset options, episode lengths, sizes, poses.

Each check raises ``ValueError`` naming the argument, its value and what is allowed (or
:class:`ResetNeeded` for a step out of order), so that a bad input never runs silently.

Limits (what could exhaust the machine or lose all precision):

- :data:`MAX_AGENTS`: followers in one world, ``num_envs * n_followers`` (and ``n_followers``
  alone), checked before anything is allocated; the environment variable ``VFL_ENV_MAX_AGENTS``
  overrides it (read at each check), e.g. ``VFL_ENV_MAX_AGENTS=10000000``.
- :data:`MAX_COORD`: world coordinates given by the user (``leader_pose``), in metres (and
  radians for the heading): beyond it a float32 observation of a 0.1 m offset loses its digits.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

__all__ = ["ResetNeeded", "MAX_AGENTS", "MAX_COORD", "max_agents", "check_agents", "check_seed",
           "check_seeds", "check_options", "check_steps", "as_floats", "check_pose"]

MAX_AGENTS = 1_000_000
"""Default bound on ``num_envs * n_followers`` (override: env var ``VFL_ENV_MAX_AGENTS``)."""
MAX_COORD = 1e6
"""Bound on the magnitude of user-given world coordinates (m) and headings (rad)."""
_ENV_VAR = "VFL_ENV_MAX_AGENTS"


class ResetNeeded(RuntimeError):
    """``step()`` before the first ``reset()``, or a single env stepped after its episode ended."""


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def max_agents() -> int:
    """The bound on followers per world: ``$VFL_ENV_MAX_AGENTS`` if set, else :data:`MAX_AGENTS`."""
    text = os.environ.get(_ENV_VAR)
    if text is None:
        return MAX_AGENTS
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ValueError(f"environment variable {_ENV_VAR} must be an integer >= 1, got {text!r}")
    return value


def check_agents(n_followers, num_envs=1) -> None:
    """Refuse ``num_envs * n_followers`` above :func:`max_agents` (integers only; other types are
    left to the caller's own check)."""
    if not (_is_int(n_followers) and _is_int(num_envs)):
        return
    limit = max_agents()
    total = int(n_followers) * int(num_envs)
    if total > limit:
        what = (f"n_followers={n_followers}" if num_envs == 1
                else f"num_envs={num_envs} x n_followers={n_followers} = {total}")
        raise ValueError(f"{what} exceeds the limit of {limit} followers per world; lift it with the "
                         f"environment variable {_ENV_VAR} (or vfl_env.sim.validate.MAX_AGENTS)")


def check_seed(seed, name: str = "seed") -> int | None:
    """``None`` or an integer >= 0 (Python or numpy; Gymnasium refuses negative seeds too), as int."""
    if seed is None:
        return None
    if not _is_int(seed) or seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def check_seeds(seed, num_envs: int) -> list[int | None]:
    """A vector env's ``reset(seed=...)``: None, one base seed (env i gets ``seed + i``) or a list
    or tuple of ``num_envs`` seeds; the per-env seeds."""
    if seed is None:
        return [None] * num_envs
    if _is_int(seed):
        base = check_seed(seed)
        return [base + i for i in range(num_envs)]
    if not isinstance(seed, (list, tuple)):
        raise ValueError(f"seed must be None, an integer >= 0 or a list of {num_envs} such seeds, "
                         f"got {seed!r}")
    if len(seed) != num_envs:
        raise ValueError(f"seed list must have num_envs={num_envs} entries, got {len(seed)}: {seed!r}")
    return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]


def check_options(options, known) -> Mapping:
    """Reset ``options``: None or a mapping (its keys are the caller's business)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be None or a dict with keys among {list(known)}, "
                         f"got {type(options).__name__} {options!r}")
    return options


def check_steps(value, name: str) -> int | None:
    """An episode length: None or an integer >= 1."""
    if value is not None and (not _is_int(value) or value < 1):
        raise ValueError(f"{name} must be None or an integer >= 1, got {value!r}")
    return None if value is None else int(value)


def as_floats(value, name: str, allowed: str) -> np.ndarray:
    """``value`` as a float array, refusing text, complex numbers and non-finite entries."""
    try:
        arr = np.asarray(value)
        if arr.dtype.kind == "c":
            raise TypeError("complex")
        arr = arr.astype(float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {allowed}, got {value!r}") from exc
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {allowed} (finite), got {value!r}")
    return arr


def check_pose(value, name: str, shapes) -> np.ndarray:
    """World pose(s) ``(x, y, theta)`` with every entry within :data:`MAX_COORD`."""
    allowed = f"finite (x, y, theta) with |entries| <= {MAX_COORD:g}"
    pose = as_floats(value, name, allowed)
    if pose.shape not in shapes:
        raise ValueError(f"{name} must be {allowed} of shape {' or '.join(map(str, shapes))}, "
                         f"got shape {pose.shape}: {value!r}")
    big = float(np.max(np.abs(pose))) if pose.size else 0.0
    if big > MAX_COORD:
        raise ValueError(f"{name} must be {allowed} (metres, radians: beyond that float32 observations "
                         f"lose their precision), got {value!r}")
    return pose

