"""One rule for turning results into JSON, used by every JSON file the ``vfl`` commands write.

:func:`jsonable` returns plain Python values that :func:`json.dumps` writes as strict JSON
(``allow_nan=False`` holds), by this rule:

=============================================  ===============================================
value                                          becomes
=============================================  ===============================================
``dict``                                       ``dict`` with ``str(key)`` keys, values converted
``list``, ``tuple``, ``numpy.ndarray``         ``list``, items converted
``bool``, ``numpy.bool_``                      ``bool``
``int``, ``numpy.integer``                     ``int`` (an ``IntEnum`` stays itself: an int)
``float``, ``numpy.floating``                  ``float``; rounded to ``digits`` decimals if given
``NaN``, ``inf``, ``-inf``                     ``None`` (JSON ``null``: "no value")
``str``, ``None``                              unchanged
anything else                                  its ``repr`` (a note, not a value to read back)
=============================================  ===============================================

:func:`agents.common.paths.write_json` writes ``jsonable(data)`` atomically.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["jsonable"]


def jsonable(value: Any, digits: int | None = None) -> Any:
    """``value`` as plain JSON values by the rule of this module; ``digits``: round floats to it.

    >>> jsonable({"a": (np.float32(0.5), np.int64(2)), 3: [float("nan"), -math.inf, np.bool_(True)]})
    {'a': [0.5, 2], '3': [None, None, True]}
    >>> jsonable(np.array([1 / 3, 2.0]), digits=4)
    [0.3333, 2.0]
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, digits) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), digits)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            return None
        return v if digits is None else round(v, digits)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (str, int)) or value is None:
        return value
    return repr(value)
