"""A hand-written follower for ``vfl evaluate``: a proportional controller on the observation.

The leader's position ``p = (p1, p2)`` in the follower's image plane should sit at the slot
``p* = (p1_star, p2_star)``.  The follower drives at the leader's nominal speed plus ``k_v`` times
how far the leader is ahead of the slot, and turns ``k_w`` times how far it is to the side (all of
it read from the observation's named entries, so it works whatever ``sensing`` is).

Evaluate it against the baselines from the folder holding this file::

    vfl evaluate --policies mine=./my_follower.py:make observer-tuned fl-tuned --out plots

The protocol (docs/policies.md): ``make(env)`` returns an object whose ``predict`` maps a batch of
observations ``(S, D)`` to actions ``(S, 2)`` in [-1, 1] and passes ``state`` through.
"""

import numpy as np


class ProportionalFollower:
    def __init__(self, names, v_max, w_max, speed=1.0, k_v=1.0, k_w=2.0):
        self.i = {name: k for k, name in enumerate(names)}
        self.v_max, self.w_max = v_max, w_max
        self.speed, self.k_v, self.k_w = speed, k_v, k_w

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)  # (S, D): one row per seed (or per follower of a formation)
        ahead = obs[:, self.i["p1"]] - obs[:, self.i["p1_star"]]
        aside = obs[:, self.i["p2"]] - obs[:, self.i["p2_star"]]
        v = self.speed + self.k_v * ahead  # m/s
        w = self.k_w * aside  # rad/s
        actions = np.stack([v / self.v_max, w / self.w_max], axis=1)  # normalised, (S, 2)
        return np.clip(actions, -1.0, 1.0).astype(np.float32), state


def make(env):
    """The policy factory ``vfl`` calls with the env it will run (single, vector or formation)."""
    env = env.unwrapped
    return ProportionalFollower(env.observation_names, env.config.v_max, env.config.w_max)
