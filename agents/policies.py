"""Policy specs for the command line: ``make_policy(spec, env)`` -> an object with SB3's ``predict``."""

from __future__ import annotations

from typing import Any

import numpy as np


class RandomPolicy:
    """Uniform random normalised actions (a sanity floor for benchmarks), seeded."""

    def __init__(self, seed: int | None = 0):
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)
        shape = obs.shape[:-1] + (2,)
        return self.rng.uniform(-1, 1, shape).astype(np.float32), state


POLICY_SPECS: dict[str, str] = {"random": "uniform random actions"}


def make_policy(spec: str, env: Any) -> Any:
    """Build the policy named by ``spec`` for ``env`` (see :data:`POLICY_SPECS`)."""
    if spec == "random":
        return RandomPolicy()
    raise ValueError(f"policy must be one of {sorted(POLICY_SPECS)}, got {spec!r}")
