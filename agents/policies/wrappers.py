"""The policy input of the project's learned followers as public wrappers, for any SB3 project.

The shipped follower (``agents/pretrained``) does not read the env's observation directly: it reads
the last ``length`` observations and its own last ``length`` actions (:mod:`agents.policies.history`).
:class:`HistoryObservation` builds that vector inside a single Gymnasium env, so the ordinary SB3
path works as it does for any env::

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize
    from agents.policies.wrappers import HistoryObservation

    venv = make_vec_env("vfl_env/FollowTheLeader-v1", n_envs=4, seed=0,
                        env_kwargs={"sensing": "pose"},
                        wrapper_class=HistoryObservation, wrapper_kwargs={"length": 4})
    venv = VecNormalize.load("agents/pretrained/vecnormalize.pkl", venv)
    venv.training, venv.norm_reward = False, False
    model = PPO.load("agents/pretrained/model.zip", device="cpu")
    mean, std = evaluate_policy(model, venv, n_eval_episodes=8)

The VecEnv form is :class:`agents.policies.history.VecHistory` (what ``vfl train`` wraps its vector envs in);
both fill the vector through :class:`agents.policies.history.History`, the one implementation, so the
wrapped env, the VecEnv wrapper and :class:`agents.policies.sb3.SB3Policy` give the same input.

>>> import gymnasium as gym, vfl_env
>>> env = HistoryObservation(gym.make("vfl_env/FollowTheLeader-v1", sensing="pose"), length=4)
>>> env.observation_space.shape  # 4 frames of 5 entries + 4 actions of 2
(28,)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.policies.features import VecFeatures, add_features, feature_space
from agents.policies.history import History, VecHistory, history_space

__all__ = ["FeatureObservation", "HistoryObservation", "VecFeatures", "VecHistory"]


class HistoryObservation(gym.Wrapper):
    """Gymnasium wrapper: the observation becomes ``[o_t, ..., o_{t-k+1}, a_{t-1}, ..., a_{t-k}]``.

    ``length`` (``k``, an integer >= 1) frames of the wrapped env's flat ``Box`` observation, newest
    first, then the ``k`` previous actions clipped to the action box ``[-1, 1]``; at a reset every
    frame is the first observation and the previous actions are zero
    (:class:`agents.policies.history.History`).
    """

    def __init__(self, env: gym.Env, length: int = 4):
        super().__init__(env)
        obs_space, act_space = env.observation_space, env.action_space
        if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
            raise ValueError(f"HistoryObservation needs a flat Box observation space, got {obs_space}")
        if not isinstance(act_space, spaces.Box):
            raise ValueError(f"HistoryObservation needs a Box action space, got {act_space}")
        act_dim = int(np.prod(act_space.shape))
        self.history = History(length, obs_space.shape[0], act_dim)
        self.observation_space = history_space(obs_space, self.history.length, act_dim)

    @property
    def length(self) -> int:
        return self.history.length

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self.history.reset(np.asarray(obs)[None])[0], info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        value = self.history.push(np.asarray(obs)[None], np.asarray(action, dtype=np.float32)[None])
        return value[0], reward, terminated, truncated, info


class FeatureObservation(gym.ObservationWrapper):
    """Gymnasium wrapper: each observation gets the features of ``features`` appended
    (:func:`agents.policies.features.add_features`; ``"slot_error"``: ``e1, e2, e_sep, e_bearing``).
    The entries are named by the env's ``observation_names``.  Put it inside
    :class:`HistoryObservation`, as ``vfl train`` does (features of each frame, then the history)."""

    def __init__(self, env: gym.Env, features: str | None = "slot_error"):
        super().__init__(env)
        self.names = tuple(env.unwrapped.observation_names)
        self.kind = features
        self.observation_space = feature_space(env.observation_space, self.names, features)

    def observation(self, observation):
        return add_features(np.asarray(observation)[None], self.names, self.kind)[0]
