"""Why an episode ended, as the one label every table, page and file of ``agents`` shows.

The envs report :class:`vfl_env.sim.end_reason.EndReason` codes (NONE=0, COLLISION=1, LOST_SIGHT=2,
PARENT_LOST=3, TIME_LIMIT=4); :func:`end_reason_name` turns a code, a member or a name into the
reason's lower-case name, and an episode that did not end early (``none``, ``time_limit``) into
``lasted``: ``""`` in the benchmark and Sec. V, ``"truncated"`` on the claims' pages.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vfl_env.sim.end_reason import EndReason

__all__ = ["end_reason_name"]


def end_reason_name(value: Any, lasted: str = "") -> str:
    """The name of an end reason given as a string (``""``, ``"collision"``, ...), an int code or an
    ``IntEnum`` member; ``lasted`` for none and for the time limit (the episode did not end early).
    ``ValueError`` for an int that is no code.

    >>> end_reason_name(2), end_reason_name("collision"), end_reason_name(4), end_reason_name("")
    ('lost_sight', 'collision', '', '')
    >>> end_reason_name(0, lasted="truncated"), end_reason_name(1, lasted="truncated")
    ('truncated', 'collision')
    """
    if isinstance(value, (str, np.str_)):
        name = str(value).lower()
    else:
        try:
            code = int(value)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"end_reason must be a name or an int code, got {value!r}") from exc
        if code not in set(EndReason):
            raise ValueError(f"end_reason code must be one of {[int(r) for r in EndReason]}, got {value!r}")
        name = EndReason(code).name.lower()
    return lasted if name in ("", "none", "time_limit") else name
