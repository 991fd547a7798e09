"""Why a follower's episode ended: the numeric ``info["end_reason"]`` of every env kind."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["EndReason", "TERMINATING"]


class EndReason(IntEnum):
    """``info["end_reason"]`` codes (plain integers in the info; ``EndReason(code).name.lower()``
    gives a label).

    ===  ===============  ===================================================================
    0    ``NONE``         the episode goes on (also: a follower that ended in an earlier step)
    1    ``COLLISION``    ``|p| < r_min``: too close to its parent (terminated)
    2    ``LOST_SIGHT``   ``|p| > r_max``: its parent is out of sight (terminated)
    3    ``PARENT_LOST``  its parent ended this step or earlier (terminated)
    4    ``TIME_LIMIT``   the episode reached its length (truncated)
    ===  ===============  ===================================================================
    """

    NONE = 0
    COLLISION = 1
    LOST_SIGHT = 2
    PARENT_LOST = 3
    TIME_LIMIT = 4


#: the codes that terminate a follower's episode (``terminated``); ``TIME_LIMIT`` truncates it
TERMINATING = frozenset({EndReason.COLLISION, EndReason.LOST_SIGHT, EndReason.PARENT_LOST})
