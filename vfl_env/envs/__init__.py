"""Gymnasium and PettingZoo glue over :mod:`vfl_env.sim`."""

from vfl_env.envs.formation import FormationParallelEnv
from vfl_env.envs.formation_vector import FormationVectorEnv
from vfl_env.envs.single import FollowTheLeaderEnv
from vfl_env.envs.vector import FollowTheLeaderVectorEnv

__all__ = ["FollowTheLeaderEnv", "FollowTheLeaderVectorEnv", "FormationParallelEnv", "FormationVectorEnv"]
