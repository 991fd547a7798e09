"""What a learned follower sees besides the env's observation, in numpy alone (no SB3, no torch):
the slot-error features (:func:`add_features`, see :mod:`agents.policies.features`) and the
observation-and-action history (:class:`History`, see :mod:`agents.policies.history`).

The one implementation of each, used by the SB3 training wrappers of those two modules
(``VecFeatures``, ``VecHistory``) and by :class:`agents.policies.sb3.SB3Policy` at evaluation, which
imports this module and not theirs, so that running a saved follower needs no SB3 import.

>>> import numpy as np
>>> names = ("p1", "p2", "phi", "p1_star", "p2_star")
>>> [round(float(x), 4) for x in add_features(np.array([[0.0, 2.0, 0.0, 1.0, 0.0]]), names, "slot_error")[0]]
[0.0, 2.0, 0.0, 1.0, 0.0, -1.0, 2.0, 1.0, 1.5708]
>>> History(length=2, obs_dim=1, act_dim=1).reset(np.array([[1.0]]))
array([[1., 1., 0., 0.]], dtype=float32)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

__all__ = ["FEATURE_KINDS", "feature_names", "add_features", "feature_space", "History", "history_space"]

#: ``None`` (the raw observation) or ``"slot_error"``
FEATURE_KINDS = (None, "slot_error")
_NEEDED = ("p1", "p2", "p1_star", "p2_star")


def _check(names: Sequence[str], kind: str | None) -> None:
    if kind not in FEATURE_KINDS:
        raise ValueError(f"features must be one of {FEATURE_KINDS}, got {kind!r}")
    if kind is not None and not set(_NEEDED) <= set(names):
        raise ValueError(f"features={kind!r} needs observation entries {_NEEDED}, got {tuple(names)} "
                         "(use sensing='pose' or 'position')")


def feature_names(names: Sequence[str], kind: str | None) -> tuple[str, ...]:
    """The entry names after :func:`add_features`."""
    _check(names, kind)
    return tuple(names) + (() if kind is None else ("e1", "e2", "e_sep", "e_bearing"))


def add_features(obs: np.ndarray, names: Sequence[str], kind: str | None) -> np.ndarray:
    """``obs`` ``(B, D)`` with its entries ``names``, plus the features of ``kind``, float32."""
    _check(names, kind)
    obs = np.asarray(obs, dtype=np.float32)
    if kind is None:
        return obs
    idx = [list(names).index(n) for n in _NEEDED]
    p, ps = obs[:, idx[:2]].astype(np.float64), obs[:, idx[2:]].astype(np.float64)
    e = p - ps
    sep = np.hypot(p[:, 0], p[:, 1]) - np.hypot(ps[:, 0], ps[:, 1])
    bearing = np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(ps[:, 1], ps[:, 0])
    bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
    return np.concatenate([obs, e, sep[:, None], bearing[:, None]], axis=1).astype(np.float32)


def feature_space(space: spaces.Box, names: Sequence[str], kind: str | None) -> spaces.Box:
    """The Box of :func:`add_features`' output for observations in ``space`` with entries ``names``."""
    extra = len(feature_names(names, kind)) - len(names)
    bound = np.float32(np.hypot(space.high[list(names).index("p1")], space.high[list(names).index("p2")])
                       if kind else 0.0)
    high = np.concatenate([space.high, np.full(extra, bound, dtype=np.float32)])
    low = np.concatenate([space.low, -np.full(extra, bound, dtype=np.float32)])
    return spaces.Box(low, high, dtype=np.float32)


class History:
    """Batched history state: ``value`` is ``(B, length * (obs_dim + act_dim))`` float32."""

    def __init__(self, length: int, obs_dim: int, act_dim: int = 2, batch: int | None = None):
        if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or length < 1:
            raise ValueError(f"history length must be an integer >= 1, got {length!r}")
        self.length, self.obs_dim, self.act_dim = int(length), int(obs_dim), int(act_dim)
        self.value = None if batch is None else np.zeros((batch, self.dim), dtype=np.float32)

    @property
    def dim(self) -> int:
        return self.length * (self.obs_dim + self.act_dim)

    @property
    def _split(self) -> int:
        return self.length * self.obs_dim

    def reset(self, obs: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Start new episodes in ``rows`` (all when None) from their first observations ``obs``."""
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        if rows is None:
            self.value = np.zeros((obs.shape[0], self.dim), dtype=np.float32)
            rows = np.arange(obs.shape[0])
        rows = np.asarray(rows)
        self.value[rows] = 0.0
        self.value[rows, : self._split] = np.tile(obs[rows] if obs.shape[0] == len(self.value) else obs,
                                                  self.length)
        return self.value.copy()

    def push(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """After taking ``actions`` (``(B, act_dim)``), the next observations ``obs`` arrived."""
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        act = np.clip(np.asarray(actions, dtype=np.float32).reshape(-1, self.act_dim), -1.0, 1.0)
        s, d, m = self._split, self.obs_dim, self.act_dim
        new = np.empty_like(self.value)
        new[:, :d] = obs
        new[:, d:s] = self.value[:, : s - d]
        new[:, s : s + m] = act
        new[:, s + m :] = self.value[:, s : self.dim - m]
        self.value = new
        return self.value.copy()


def history_space(obs_space: spaces.Box, length: int, act_dim: int = 2) -> spaces.Box:
    """The Box of the history vector built from ``obs_space`` frames and normalised actions."""
    low = np.concatenate([np.tile(obs_space.low, length), -np.ones(length * act_dim)])
    high = np.concatenate([np.tile(obs_space.high, length), np.ones(length * act_dim)])
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
