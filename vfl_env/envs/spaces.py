"""Gymnasium spaces built from a world config (shared by every env kind)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from vfl_env.sim.config import WorldConfig
from vfl_env.sim.world import observation_bounds


def observation_space(config: WorldConfig) -> spaces.Box:
    low, high = observation_bounds(config)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def action_space() -> spaces.Box:
    return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)
