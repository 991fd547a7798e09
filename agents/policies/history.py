"""A short observation-and-action history, so that a memoryless policy can infer the leader's motion.

With ``leader_velocity="hidden"`` one observation does not tell how fast the leader moves: a
policy that sees only the current image has a speed-dependent steady-state error (like the
paper's controller 1 without feedforward).  Its last few observations and its own last actions do
tell (the follower's own speed equals the leader's in steady state), so the learned followers see

    [o_t, o_{t-1}, ..., o_{t-k+1}, a_{t-1}, a_{t-2}, ..., a_{t-k}]

(``k = length`` frames of the raw observation, newest first, and the ``k``
previous normalised actions, clipped to [-1, 1]).  At an episode's start every frame is the first
observation and the previous actions are zero.  :class:`History` is the one implementation, used
by the training wrapper :class:`VecHistory` and by :class:`agents.policies.sb3.SB3Policy` at
evaluation, so both see exactly the same vectors; it lives in :mod:`agents.policies.inputs` (numpy
only, which the evaluation imports) and is re-exported here.

>>> import numpy as np
>>> h = History(length=2, obs_dim=1, act_dim=1)
>>> h.reset(np.array([[1.0]]))
array([[1., 1., 0., 0.]], dtype=float32)
>>> h.push(np.array([[0.5]]), np.array([[2.0]]))  # the action is clipped to 1
array([[0.5, 1. , 1. , 0. ]], dtype=float32)
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn, VecEnvWrapper

from agents.policies.inputs import History, history_space

__all__ = ["History", "VecHistory", "history_space"]


class VecHistory(VecEnvWrapper):
    """SB3 wrapper: each observation becomes the history vector of :class:`History`.

    A finished slot's ``terminal_observation`` is the history ending in its last observation; the
    slot then restarts from the new episode's first observation.
    """

    def __init__(self, venv: VecEnv, length: int = 4):
        obs_space = venv.observation_space
        if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
            raise ValueError(f"VecHistory needs a flat Box observation space, got {obs_space}")
        act_dim = int(np.prod(venv.action_space.shape))
        self.history = History(length, obs_space.shape[0], act_dim)
        super().__init__(venv, observation_space=history_space(obs_space, length, act_dim))
        self._actions = np.zeros((venv.num_envs, act_dim), dtype=np.float32)

    def reset(self) -> np.ndarray:
        return self.history.reset(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        done_rows = np.flatnonzero(dones)
        if done_rows.size:
            terminal = np.array(obs, dtype=np.float32, copy=True)
            for i in done_rows:
                terminal[i] = infos[i]["terminal_observation"]
            final = self.history.push(terminal, self._actions)  # live rows: terminal == obs
            for i in done_rows:
                infos[i]["terminal_observation"] = final[i]
            return self.history.reset(obs, rows=done_rows), rewards, dones, infos
        return self.history.push(obs, self._actions), rewards, dones, infos
