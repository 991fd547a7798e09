"""The single-follower training env: groups of envs, each group one scenario of the training
distribution (:func:`agents.benchmark.distribution.sample_scenarios`), re-drawn during training.

:class:`ScenarioVecEnv` holds ``groups`` :class:`vfl_env.FollowTheLeaderVectorEnv` of
``envs_per_group`` envs each (one config per group: leader speed band, turn-rate bound and
bandwidth, slot, ``dt``, noise, dropout; each env of a group draws its own random leader trajectory
and start), concatenated by :class:`agents.training.vec.VectorEnvAdapter`.  Stepping a group costs about
as much as stepping one env, so many envs per group buy samples cheaply, and many re-draws buy
scenario variety: :meth:`ScenarioVecEnv.redraw` replaces every group by a fresh scenario, and
:class:`RedrawCallback` calls it every ``every`` rollouts and restarts the episodes (a rollout
boundary is a time-limit cut for the learner: the last value is bootstrapped).

Draw ``d`` of a run seeded ``s`` uses ``sample_scenarios(groups, seed=s * 1_000_000 + d)``; with
``gap`` (``vfl train --gap``) each group also draws those reality-gap keywords within their ranges
(domain randomisation; off by default, the same draws as without).  Every config passes
:func:`agents.benchmark.distribution.check_training` before an env is built.

>>> venv = ScenarioVecEnv(groups=2, envs_per_group=3, seed=0)
>>> venv.num_envs, len(venv.scenarios), venv.reset().shape
(6, 2, (6, 5))
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.callbacks import BaseCallback

from agents.benchmark.distribution import check_training, sample_scenarios
from agents.training.vec import VectorEnvAdapter

__all__ = ["draw_seed", "ScenarioVecEnv", "RedrawCallback"]


def _count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def draw_seed(run_seed: int, draw: int) -> int:
    """The ``sample_scenarios`` seed of training draw ``draw`` of a run seeded ``run_seed``."""
    return int(run_seed) * 1_000_000 + int(draw)

class ScenarioVecEnv(VectorEnvAdapter):
    """``groups x envs_per_group`` training envs; ``obs_config``: the observation keywords
    (``sensing``, ``leader_velocity``) every group shares; ``maneuvers`` and ``weights``: the
    leaders' mix of :func:`agents.benchmark.distribution.sample_scenarios` (None: the random leader);
    ``gap``: the reality-gap ranges it draws per group (None: none)."""

    def __init__(self, groups: int, envs_per_group: int, seed: int = 0,
                 obs_config: dict[str, Any] | None = None, maneuvers: Any = None, weights: Any = None,
                 gap: dict[str, Any] | None = None):
        self.groups = _count("groups", groups)
        self.envs_per_group = _count("envs_per_group", envs_per_group)
        self.scenario_seed = int(seed)
        self.obs_config = dict(obs_config or {})
        self.maneuvers, self.weights = maneuvers, weights
        self.gap = dict(gap or {})
        self.draw = 0
        self._base_seed: int | None = None
        super().__init__(self._build())

    def _build(self) -> list:
        from vfl_env import FollowTheLeaderVectorEnv

        self.scenarios = sample_scenarios(self.groups, seed=draw_seed(self.scenario_seed, self.draw),
                                          maneuvers=self.maneuvers, weights=self.weights, gap=self.gap)
        envs = []
        for s in self.scenarios:
            config = {**s.config(), **self.obs_config}
            check_training(config)
            envs.append(FollowTheLeaderVectorEnv(num_envs=self.envs_per_group,
                                                 autoreset_mode=AutoresetMode.SAME_STEP, **config))
        return envs

    def seed(self, seed: int | None = None) -> list[int | None]:
        self._base_seed = seed
        return super().seed(seed)

    def load_draw(self, draw: int) -> None:
        """Rebuild the groups of draw ``draw`` (a resumed run; its state is loaded next)."""
        if draw != self.draw:
            self.draw = int(draw)
            for env in self.envs:
                env.close()
            self.envs = self._build()

    def redraw(self) -> None:
        """Replace every group by a new scenario (call ``reset()`` next); its envs are seeded
        ``base + draw * num_envs + j`` (``base``: the last ``seed()``, 0 if none)."""
        self.draw += 1
        for env in self.envs:
            env.close()
        self.envs = self._build()
        super().seed((self._base_seed or 0) + self.draw * self.num_envs)


class RedrawCallback(BaseCallback):
    """Every ``every`` rollouts: :meth:`ScenarioVecEnv.redraw`, then restart all episodes."""

    def __init__(self, scenario_env: ScenarioVecEnv, every: int):
        super().__init__()
        self.scenario_env = scenario_env
        self.every = _count("redraw_every", every)
        self.rollouts = 0

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self.rollouts += 1
        if self.rollouts % self.every:
            return
        self.scenario_env.redraw()
        env = self.model.get_env()
        self.model._last_obs = env.reset()
        self.model._last_episode_starts = np.ones(env.num_envs, dtype=bool)
        if getattr(self.model, "_vec_normalize_env", None) is not None:  # off-policy algorithms
            self.model._last_original_obs = self.model._vec_normalize_env.get_original_obs()
