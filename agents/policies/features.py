"""Observation features of the learned followers: the slot error in Cartesian and polar form.

The env observes the leader's image position ``p`` and the slot ``p*`` (``p1, p2, p1_star, p2_star``);
a network could compute the error itself, but handing it over makes one policy fit every slot of
the training annulus.  ``kind="slot_error"`` appends four entries to each observation:

==============  ==================================================================
``e1, e2``      ``p - p*`` (image plane)
``e_sep``       ``|p| - |p*|``: separation error
``e_bearing``   ``atan2(p2, p1) - atan2(p2*, p1*)`` wrapped to ``[-pi, pi)``: bearing error
==============  ==================================================================

:func:`add_features` is the one implementation, used by the training wrapper :class:`VecFeatures`
and by :class:`agents.policies.sb3.SB3Policy` at evaluation.

>>> import numpy as np
>>> names = ("p1", "p2", "phi", "p1_star", "p2_star")
>>> [round(float(x), 4) for x in add_features(np.array([[0.0, 2.0, 0.0, 1.0, 0.0]]), names, "slot_error")[0]]
[0.0, 2.0, 0.0, 1.0, 0.0, -1.0, 2.0, 1.0, 1.5708]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn, VecEnvWrapper

__all__ = ["FEATURE_KINDS", "feature_names", "add_features", "feature_space", "VecFeatures"]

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


class VecFeatures(VecEnvWrapper):
    """SB3 wrapper: every observation (and ``terminal_observation``) gets the features of ``kind``."""

    def __init__(self, venv: VecEnv, names: Sequence[str], kind: str | None = "slot_error"):
        space = venv.observation_space
        if not isinstance(space, spaces.Box) or space.shape != (len(names),):
            raise ValueError(f"VecFeatures needs a flat Box of {len(names)} entries {tuple(names)}, "
                             f"got {space}")
        self.names, self.kind = tuple(names), kind
        super().__init__(venv, observation_space=feature_space(space, names, kind))

    def reset(self) -> np.ndarray:
        return add_features(self.venv.reset(), self.names, self.kind)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = add_features(
                np.asarray(infos[i]["terminal_observation"])[None], self.names, self.kind)[0]
        return add_features(obs, self.names, self.kind), rewards, dones, infos
