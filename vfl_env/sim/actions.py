"""The normalised action mapping shared by every env kind and by the scripted controllers.

An action ``a = (a_v, a_w)`` in ``[-1, 1]^2`` commands ``v = a_v * v_max`` (m/s) and
``w = a_w * w_max`` (rad/s).  Actions outside the box are clipped to it (the actuators saturate);
NaN, infinite or wrongly shaped actions are refused, and so are bools and strings (numpy would read
``True`` as 1.0 and ``"0.5"`` as 0.5).
"""

from __future__ import annotations

import numpy as np

__all__ = ["action_to_velocity", "velocity_to_action", "check_action"]


def action_to_velocity(action: np.ndarray, v_max: float, w_max: float) -> np.ndarray:
    """Normalised action ``(..., 2)`` to physical ``(v, w)``, clipping ``a`` to ``[-1, 1]``."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    return a * np.array([v_max, w_max])


def velocity_to_action(velocity: np.ndarray, v_max: float, w_max: float) -> np.ndarray:
    """Physical ``(v, w)`` ``(..., 2)`` to the normalised action, saturated to ``[-1, 1]``."""
    u = np.asarray(velocity, dtype=float)
    return np.clip(u / np.array([v_max, w_max]), -1.0, 1.0).astype(np.float32)


def check_action(action: object, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """Return ``action`` as a float array of ``shape`` or raise ``ValueError`` saying what is wrong.

    A batch of one (``(1,) + shape``, what SB3's ``predict`` returns for one observation) is accepted.
    """
    if _not_real(action):  # numpy would read True as 1.0 and "0.5" as 0.5
        raise ValueError(f"{name} must be real numbers of shape {shape}, not bools or strings, "
                         f"got {action!r}")
    try:
        a = np.asarray(action)
        if a.dtype.kind == "c":  # a cast to float would drop the imaginary part silently
            raise TypeError("complex action")
        a = a.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be real numbers of shape {shape}, got {action!r}") from exc
    if a.shape == (1,) + tuple(shape):  # a batch of one, as SB3's predict returns for one obs
        a = a[0]
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {a.shape}: {action!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {action!r}")
    return a


def _not_real(action: object) -> bool:
    """Whether ``action`` is, or holds, a bool or a string (a list, tuple or array of them)."""
    if isinstance(action, (bool, np.bool_, str, bytes)):
        return True
    if isinstance(action, np.ndarray):
        if action.dtype.kind in "bUS":
            return True
        return action.dtype.kind == "O" and any(_not_real(x) for x in action.ravel())
    if isinstance(action, (list, tuple)):
        return any(_not_real(x) for x in action)
    return False
