"""The formation as a BenchMARL task: ``VflTask.FORMATION.get_task(config={...})``.

BenchMARL builds its environments from task enums; this one wraps
``vfl_env.formation_v1.parallel_env(**config)`` in TorchRL's ``PettingZooWrapper`` (one group of
followers, continuous actions, an agent mask for followers that have ended).  ``config`` holds
``formation_v1.parallel_env`` keywords (``n_followers``, ``formation``, ``max_cycles``, any
:class:`vfl_env.sim.WorldConfig` field); ``max_cycles`` defaults to the config's horizon.

Needs ``benchmarl`` (with ``torchrl < 0.12``; ``make test-clients`` installs it)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from agents.training.benchmarl_task import VflTask

    task = VflTask.FORMATION.get_task(config={"n_followers": 3, "max_cycles": 200})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()
"""

from __future__ import annotations

import copy
from typing import Any

from benchmarl.environments.common import Task, TaskClass
from torchrl.data import Composite
from torchrl.envs import EnvBase, PettingZooWrapper

__all__ = ["VflTask", "FormationTask"]


def _keep(spec: Composite, groups, key: str) -> Composite:
    """``spec`` with only ``key`` left in each group."""
    spec = spec.clone()
    for group in groups:
        for k in list(spec[group].keys()):
            if k != key:
                del spec[group][k]
    return spec


class FormationTask(TaskClass):
    """The TaskClass of :class:`VflTask` members."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any):
        from vfl_env import formation_v1

        config = copy.deepcopy(self.config)
        return lambda: PettingZooWrapper(formation_v1.parallel_env(**config), use_mask=True,
                                         categorical_actions=False, seed=seed, device=device)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        from vfl_env import formation_v1

        return int(formation_v1.parallel_env(**self.config).max_cycles)  # the config's horizon

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        return _keep(env.observation_spec, self.group_map(env), "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return _keep(env.observation_spec, self.group_map(env), "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        return "vfl_env"


class VflTask(Task):
    """BenchMARL tasks of vfl-env (give their config with ``get_task(config={...})``)."""

    FORMATION = None

    @staticmethod
    def associated_class():
        return FormationTask
