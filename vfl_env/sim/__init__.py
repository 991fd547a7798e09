"""Pure math of vfl-env: camera, kinematics, maneuvers, formations, sensing, the step kernel, world.

Nothing here imports gymnasium or pettingzoo; every env kind and the baselines call these functions.
The hot path is :mod:`vfl_env.sim.kernel` (compiled with numba, see :mod:`vfl_env.sim.jit`); the
vectorised numpy modules are for design and analysis, and are the kernel's test oracle.
"""

from vfl_env.sim.actions import action_to_velocity, check_action, velocity_to_action
from vfl_env.sim.config import WorldConfig, make_config
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.maneuvers import MANEUVERS, Maneuver, make_maneuver
from vfl_env.sim.world import World, info_arrays, observation_bounds, observation_names, reset_options

__all__ = [
    "WorldConfig",
    "make_config",
    "EndReason",
    "Maneuver",
    "MANEUVERS",
    "make_maneuver",
    "World",
    "reset_options",
    "info_arrays",
    "observation_names",
    "observation_bounds",
    "action_to_velocity",
    "velocity_to_action",
    "check_action",
]
