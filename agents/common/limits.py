"""The commands' bounds on their work, each lifted by an environment variable (README, Robustness)."""

from __future__ import annotations

import math
import os

__all__ = ["env_limit"]


def env_limit(name: str, default: int, *, integer: bool = False) -> int | float:
    """``default``, or the environment variable ``name``: a finite number > 0 (an int when it is whole),
    or with ``integer`` an integer >= 1; ``ValueError`` naming the variable and its value otherwise."""
    value = os.environ.get(name, str(default))
    if integer:
        try:
            limit = int(value)
        except ValueError:
            limit = 0
        if limit < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        return limit
    try:
        number = float(value)
    except ValueError:
        number = 0.0
    if not 0 < number < math.inf:
        raise ValueError(f"{name} must be a number > 0, got {value!r}")
    return int(number) if number == int(number) else number
