"""vfl-env: vision-based follow-the-leader environments (Cowan, Shakernia, Vidal, Sastry, IROS 2003).

``import vfl_env`` registers ``vfl_env/FollowTheLeader-v0`` with Gymnasium.
"""

from gymnasium.envs.registration import register

from vfl_env import formation_v0
from vfl_env.envs import (
    FollowTheLeaderEnv,
    FollowTheLeaderVectorEnv,
    FormationParallelEnv,
    FormationVectorEnv,
)
from vfl_env.formation_v0 import parallel_env
from vfl_env.sim import EndReason, WorldConfig, action_to_velocity, make_config, velocity_to_action

__version__ = "0.1.0"

__all__ = [
    "FollowTheLeaderEnv",
    "FollowTheLeaderVectorEnv",
    "FormationParallelEnv",
    "FormationVectorEnv",
    "formation_v0",
    "parallel_env",
    "EndReason",
    "WorldConfig",
    "make_config",
    "action_to_velocity",
    "velocity_to_action",
]

# No max_episode_steps: the env truncates itself at its own ``max_steps`` (a registered limit would
# silently cut a user's longer episodes with a TimeLimit wrapper).
register(
    id="vfl_env/FollowTheLeader-v0",
    entry_point="vfl_env.envs.single:FollowTheLeaderEnv",
    vector_entry_point="vfl_env.envs.vector:FollowTheLeaderVectorEnv",
)
