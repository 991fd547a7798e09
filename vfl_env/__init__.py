"""vfl-env: vision-based follow-the-leader environments (Cowan, Shakernia, Vidal, Sastry, IROS 2003).

``import vfl_env`` registers ``vfl_env/FollowTheLeader-v1`` with Gymnasium.
"""

from gymnasium.envs.registration import register

from vfl_env import formation_v1
from vfl_env.envs import (
    FollowTheLeaderEnv,
    FollowTheLeaderVectorEnv,
    FormationParallelEnv,
    FormationVectorEnv,
)
from vfl_env.formation_v1 import parallel_env
from vfl_env.sim import EndReason, WorldConfig, action_to_velocity, make_config, velocity_to_action

__version__ = "0.2.0"

__all__ = [
    "FollowTheLeaderEnv",
    "FollowTheLeaderVectorEnv",
    "FormationParallelEnv",
    "FormationVectorEnv",
    "formation_v1",
    "parallel_env",
    "EndReason",
    "WorldConfig",
    "make_config",
    "action_to_velocity",
    "velocity_to_action",
]

# No max_episode_steps: the env truncates itself at its own ``max_steps`` (a registered limit would
# silently cut a user's longer episodes with a TimeLimit wrapper).
# v0 is not registered: Gymnasium itself answers gym.make("vfl_env/FollowTheLeader-v0") with
# DeprecatedEnv, "Please use `vfl_env/FollowTheLeader-v1` instead".
register(
    id="vfl_env/FollowTheLeader-v1",
    entry_point="vfl_env.envs.single:FollowTheLeaderEnv",
    vector_entry_point="vfl_env.envs.vector:FollowTheLeaderVectorEnv",
)


class DeprecatedModule(ImportError):
    """An env module version that was replaced (as PettingZoo's own ``DeprecatedModule``)."""


def __getattr__(name: str):
    if name == "formation_v0":
        raise DeprecatedModule(
            "formation_v0 was replaced by formation_v1 in vfl-env 0.2.0: starts and sensing noise are "
            "now drawn counter-based from the seed (same distributions, other observations for a given "
            "seed) and info['end_reason'] is an int code; use `from vfl_env import formation_v1`")
    raise AttributeError(f"module 'vfl_env' has no attribute {name!r}")
