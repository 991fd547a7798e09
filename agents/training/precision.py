"""Two training-recipe options for precision (the follower is scored on RMS errors of a few centimetres).

:class:`VecPrecisionReward` (hyperparameters ``precision_weight``, ``precision_scale``) adds

    precision_weight * exp(-e / precision_scale)

to every training step's reward, ``e = info["formation_error"]`` (``|p - p*|`` of the step; for a slot
whose episode ended, of the ending step).  The env's own term ``exp(-e / 0.25)`` changes by 0.09 from
``e = 0`` to ``e = 0.025``; a second term with scale 0.05 changes by 0.39 there, so that the last few
centimetres are worth learning.  Eval envs get no such term (their returns are the env's).

:class:`FreezeNormalizer` (hyperparameter ``freeze_normalizer_at``) stops the ``VecNormalize`` of the
training env from updating its statistics (observations and returns) at the first rollout start at or
past that many env steps: the network's input scale stays what it was trained on from then on.

Both are read from the hyperparameter file entry or from ``--set`` (``--set precision_weight=1``).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn, VecEnvWrapper

__all__ = ["VecPrecisionReward", "FreezeNormalizer", "KEYS"]

#: the hyperparameter keys of this module
KEYS = ("precision_weight", "precision_scale", "freeze_normalizer_at")


def _positive(name: str, value, zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
    if not ok or value < 0 or (value == 0 and not zero):
        raise ValueError(f"{name} must be a finite number {'>=' if zero else '>'} 0, got {value!r}")
    return float(value)


class VecPrecisionReward(VecEnvWrapper):
    """Add ``weight * exp(-e / scale)`` to the rewards (see the module docstring)."""

    def __init__(self, venv: VecEnv, weight: float, scale: float = 0.05):
        super().__init__(venv)
        self.weight = _positive("precision_weight", weight, zero=True)
        self.scale = _positive("precision_scale", scale)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        e = np.array([float(info["formation_error"]) for info in infos])
        bonus = self.weight * np.exp(-e / self.scale)
        return obs, (np.asarray(rewards, dtype=np.float64) + bonus).astype(np.float32), dones, infos


class FreezeNormalizer(BaseCallback):
    """Set the training ``VecNormalize``'s ``training`` to False at the first rollout start at or past
    ``at`` env steps (and at training start of a run resumed past it)."""

    def __init__(self, at: int):
        super().__init__()
        if isinstance(at, bool) or not isinstance(at, (int, np.integer)) or at < 1:
            raise ValueError(f"freeze_normalizer_at must be an integer >= 1 (env steps), got {at!r}")
        self.at = int(at)
        self.frozen_at: int | None = None

    def _freeze(self) -> None:
        normalize = self.model.get_vec_normalize_env()
        if self.frozen_at is None and normalize is not None and self.num_timesteps >= self.at:
            normalize.training = False
            self.frozen_at = int(self.num_timesteps)

    def _on_training_start(self) -> None:
        self._freeze()

    def _on_rollout_start(self) -> None:
        self._freeze()

    def _on_step(self) -> bool:
        return True
