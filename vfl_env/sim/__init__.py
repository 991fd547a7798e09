"""Pure, batched numpy math of vfl-env: camera, kinematics, maneuvers, formations, sensing, world.

Nothing here imports gymnasium or pettingzoo; every env kind and the baselines call these functions.
"""

from vfl_env.sim.actions import action_to_velocity, check_action, velocity_to_action
from vfl_env.sim.config import WorldConfig, make_config
from vfl_env.sim.maneuvers import MANEUVERS, Maneuver, make_maneuver
from vfl_env.sim.world import World, info_arrays, observation_bounds, observation_names, sample_start

__all__ = [
    "WorldConfig",
    "make_config",
    "Maneuver",
    "MANEUVERS",
    "make_maneuver",
    "World",
    "sample_start",
    "info_arrays",
    "observation_names",
    "observation_bounds",
    "action_to_velocity",
    "velocity_to_action",
    "check_action",
]
