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
and by :class:`agents.policies.sb3.SB3Policy` at evaluation; it lives in :mod:`agents.policies.inputs`
(numpy only, which the evaluation imports) and is re-exported here.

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

from agents.policies.inputs import FEATURE_KINDS, add_features, feature_names, feature_space

__all__ = ["FEATURE_KINDS", "feature_names", "add_features", "feature_space", "VecFeatures"]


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
