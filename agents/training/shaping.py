"""Training-reward shaping for the learned followers (an SB3 ``VecEnv`` wrapper).

The env's reward ``exp(-e / error_scale) - effort_weight |a|^2`` scores the formation error and
the effort, not how much the command changes from one step to the next: a follower trained on it
chatters under pixel noise.  :class:`VecRewardShaping` subtracts

    action_rate_weight * |(a_k - a_{k-1}) / dt|^2      (normalised actions clipped to [-1, 1], 1/s)

from every step's reward except an episode's first (no previous action), with each sub-env's own
``dt``, so that the penalty is ``weight`` (s^2) times the square of the ``action_rate`` metric of
``vfl evaluate``; and ``failure_penalty`` once when an episode terminates (collision or loss of
sight; not at the time limit).  The failure penalty matters once the rate penalty is on: far from
the slot the env's reward is near 0, the rate penalty makes it negative, and without a price on
failing, ending the episode (driving out of sight) becomes the better return (measured: a run with
rate weight 0.005 and no failure penalty lost 12 of 48 held-out episodes noise-free).

:func:`action_rate_penalty` is the one implementation of the rate formula.

>>> import numpy as np
>>> action_rate_penalty(np.array([[0.0, 0.0]]), np.array([[0.1, 0.0]]), np.array([0.05]), 0.01,
...                     np.array([False])).round(6).tolist()
[0.04]
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn, VecEnvWrapper

__all__ = ["action_rate_penalty", "VecRewardShaping"]


def action_rate_penalty(previous: np.ndarray, action: np.ndarray, dt: np.ndarray, weight: float,
                        first: np.ndarray) -> np.ndarray:
    """``weight * |(a - a_prev) / dt|^2`` per row of ``(B, 2)`` actions (clipped to [-1, 1]);
    0 in rows where ``first`` (the episode's first action)."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    b = np.clip(np.asarray(previous, dtype=np.float64), -1.0, 1.0)
    rate2 = np.sum(((a - b) / np.asarray(dt, dtype=np.float64)[:, None]) ** 2, axis=-1)
    return np.where(np.asarray(first, dtype=bool), 0.0, float(weight) * rate2)


def _non_negative(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
            and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


class VecRewardShaping(VecEnvWrapper):
    """Subtract :func:`action_rate_penalty` (``dt`` of each slot from its env's ``config``, read at
    every ``reset()``, so envs rebuilt with another ``dt`` are followed) and ``failure_penalty`` on
    terminations (``done`` without ``info["TimeLimit.truncated"]``) from the rewards."""

    def __init__(self, venv: VecEnv, action_rate_weight: float = 0.0, failure_penalty: float = 0.0):
        super().__init__(venv)
        self.weight = _non_negative("action_rate_weight (s^2)", action_rate_weight)
        self.failure_penalty = _non_negative("failure_penalty", failure_penalty)
        act_dim = int(np.prod(venv.action_space.shape))
        self._previous = np.zeros((self.num_envs, act_dim))
        self._first = np.ones(self.num_envs, dtype=bool)
        self._actions = np.zeros((self.num_envs, act_dim))
        self.dt = np.ones(self.num_envs)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.dt = np.array([float(c.dt) for c in self.venv.get_attr("config")])
        self._first[:] = True
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        penalty = action_rate_penalty(self._previous, self._actions, self.dt, self.weight, self._first)
        failed = np.array([bool(d) and not info.get("TimeLimit.truncated", False)
                           for d, info in zip(dones, infos)])
        penalty = penalty + self.failure_penalty * failed
        self._previous = np.clip(self._actions, -1.0, 1.0)
        self._first = np.asarray(dones, dtype=bool).copy()
        return obs, (np.asarray(rewards, dtype=np.float64) - penalty).astype(np.float32), dones, infos
