"""Batched closed-loop runs for the claims, one policy instance predicting for every env at once.

The claims need many runs that differ only in their start, their leader maneuver or their noise
level.  :func:`simulate` runs them together through the one rollout loop,
:func:`agents.common.rollout.rollout`: each :class:`Group` is one vector env (one config, B envs
with N followers each; every env its own start and, if given, its own maneuver parameters, as
``reset(options={"relative_state": ..., "params": ...})``, and seed), and all groups advance in
lockstep, their observations stacked into a single ``predict`` call of one policy
(``agents.policies.make_policy(spec, config)``), so that a sweep costs about as much as one run.
A follower's series end where it ends (NaN after).

:class:`Mixture` lets envs of one group drive different maneuvers (e.g. one turn rate each), with
:class:`Group` ``params`` given (one row per env, :meth:`Mixture.params`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.common import EnvParameters
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.maneuvers import Maneuver, make_maneuver

__all__ = ["CONTROLLERS", "env_keywords", "slot_error", "Mixture", "Group", "Rollout", "simulate"]

#: the four baselines every claim is measured for (specs of ``agents.policies.make_policy``)
CONTROLLERS = ("fl-full", "fl-speed", "fl-none", "observer")


def env_keywords(spec: str) -> dict[str, str]:
    """The env keywords ``spec`` needs (``agents.policies.ENV_REQUIREMENTS``; none for the observer)."""
    from agents.policies import ENV_REQUIREMENTS

    return dict(ENV_REQUIREMENTS.get(spec, {}))


def slot_error(relative_state: np.ndarray, slot: np.ndarray, zeta: float = 1.0) -> np.ndarray:
    """``|R(-x3) p - p*|``: the follower's offset from its slot measured in its *parent's* frame.

    ``R(-x3) p`` (``p = (x1, x2) / zeta``) is the parent's axle seen from the follower's camera in
    axes aligned with the parent's heading, i.e. minus the follower's place in the parent's frame;
    in polar form it is controller 1's separation and bearing ``(r, psi)``.  It and the image error
    ``|p - p*|`` both vanish in formation (``p = p*``, ``x3 = 0``); the slot error ignores the
    follower's heading, the image error does not (at zero slot error it is ``2 |p*| sin(|x3| / 2)``).
    """
    rel = np.asarray(relative_state, dtype=float)
    c, s = np.cos(rel[..., 2]), np.sin(rel[..., 2])
    p = rel[..., :2] / zeta
    q = np.stack([c * p[..., 0] + s * p[..., 1], -s * p[..., 0] + c * p[..., 1]], axis=-1)
    return np.linalg.norm(q - slot, axis=-1)


class Mixture(Maneuver):
    """Each env drives one of ``maneuvers``, chosen by its first parameter.

    Parameters of an env: ``(index, that maneuver's own parameters, zero padding)``, made by
    :meth:`params`.  All maneuvers must share one nominal speed (the controllers' design speed).
    """

    def __init__(self, maneuvers: Sequence[Any]):
        self.maneuvers = tuple(make_maneuver(m) for m in maneuvers)
        if not self.maneuvers:
            raise ValueError("Mixture needs at least one maneuver")
        speeds = sorted({float(m.nominal_speed) for m in self.maneuvers})
        if len(speeds) != 1:
            raise ValueError(f"Mixture maneuvers must share one nominal speed, got {speeds}")
        self._speed = speeds[0]
        self._width = 1 + max(m.n_params for m in self.maneuvers)

    @property
    def n_params(self) -> int:  # type: ignore[override]
        return self._width

    @property
    def nominal_speed(self) -> float:
        return self._speed

    def params(self, index: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """Parameters of an env driving ``maneuvers[index]`` (its own drawn from ``rng``)."""
        m = self.maneuvers[index]
        own = m.sample(rng if rng is not None else np.random.default_rng(0))
        out = np.zeros(self._width)
        out[0] = index
        out[1 : 1 + own.size] = own
        return out

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.params(0, rng)

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        p = np.asarray(params, dtype=float)
        v, w = np.zeros(t.shape), np.zeros(t.shape)
        for m, rows in self._plan(p[..., 0]):
            v[rows], w[rows] = m.velocity(t[rows], p[rows][..., 1 : 1 + m.n_params])
        return v, w

    def _plan(self, index: np.ndarray) -> list[tuple[Maneuver, tuple[np.ndarray, ...]]]:
        """``(maneuver, its rows)`` for the maneuvers ``index`` selects: kept for the last index seen
        (the env's rows change maneuver only at a reset; a step costs one comparison)."""
        cached = getattr(self, "_cache", None)
        if cached is not None and cached[0].shape == index.shape and np.array_equal(cached[0], index):
            return cached[1]
        k = np.rint(index).astype(int)
        plan = [(m, np.nonzero(k == j)) for j, m in enumerate(self.maneuvers) if (k == j).any()]
        self._cache = (index.copy(), plan)
        return plan

    def __repr__(self) -> str:
        return f"Mixture({list(self.maneuvers)!r})"


@dataclass(frozen=True)
class Group:
    """B envs of one config: the start ``relative_state`` of every follower ``(B, N, 3)`` or
    ``(B, 3)`` (x1, x2 in metres, x3 in rad), a seed per env (its noise and maneuver draws), and
    optionally the maneuver parameters ``(B, n_params)`` (else drawn by the maneuver; given, the reset
    option ``params`` of each env)."""

    config: WorldConfig
    relative_state: np.ndarray
    seeds: Sequence[int]
    params: np.ndarray | None = None

    @property
    def batch(self) -> int:
        return len(self.seeds)


@dataclass
class Rollout:
    """The recorded run of one :class:`Group`; sample ``k`` is at ``t[k] = k dt`` (0: the reset).

    Every series is NaN after its follower's termination; ``end_reason`` is the
    :class:`~vfl_env.sim.end_reason.EndReason` code: ``NONE`` for a follower that lasted the run,
    else ``COLLISION``, ``LOST_SIGHT`` or ``PARENT_LOST``, and ``end_step`` the step it ended in
    (``steps`` if it did not).
    """

    config: WorldConfig
    t: np.ndarray  #: (T + 1,) s
    error: np.ndarray  #: (T + 1, B, N) image-plane |p - p*|
    relative_state: np.ndarray  #: (T + 1, B, N, 3) exact (x1, x2, x3)
    parent_velocity: np.ndarray  #: (T, B, N, 2) the parent's (v, w) over each step (info leader_velocity)
    applied: np.ndarray  #: (T, B, N, 2) the follower's applied (v, w) (info follower_velocity)
    end_reason: np.ndarray  #: (B, N) int, EndReason codes
    end_step: np.ndarray  #: (B, N) int

    @property
    def survived(self) -> np.ndarray:
        """``(B, N)``: the follower lasted the whole run."""
        return self.end_reason == EndReason.NONE

    def image_position(self) -> np.ndarray:
        """``(T + 1, B, N, 2)``: the leader's image position ``p = (x1, x2) / zeta``."""
        return self.relative_state[..., :2] / self.config.zeta

    def slot_error(self) -> np.ndarray:
        """``(T + 1, B, N)``: :func:`slot_error` of every follower (NaN after it ended)."""
        return slot_error(self.relative_state, self.config.slots, self.config.zeta)


def _policy_parameters(config: WorldConfig) -> EnvParameters:
    return dataclasses.replace(EnvParameters.from_config(config), slots=((0.0, 0.0),))


def _reset_options(group: Group) -> dict[str, np.ndarray]:
    """The reset options of every env of ``group``, one row each: its followers' start ``(B, N, 3)``
    and, if the group has them, its maneuver parameters ``(B, n_params)``."""
    n = group.config.n_followers
    rel = np.asarray(group.relative_state, dtype=float)
    rel = np.broadcast_to(rel[:, None] if rel.ndim == 2 else rel, (group.batch, n, 3))
    options = {"relative_state": np.ascontiguousarray(rel)}
    if group.params is not None:
        params = np.asarray(group.params, dtype=float)
        if params.shape != (group.batch, group.config.maneuver.n_params) or not np.all(np.isfinite(params)):
            raise ValueError(f"params must be finite of shape ({group.batch}, "
                             f"{group.config.maneuver.n_params}), got {np.shape(group.params)}")
        options["params"] = params
    return options


def _keywords(config: WorldConfig, steps: int) -> dict[str, Any]:
    """The env keywords of ``config``, its episode ``steps`` long."""
    from vfl_env.sim.config import CONFIG_KEYWORDS

    return {**{k: getattr(config, k) for k in CONFIG_KEYWORDS}, "max_steps": steps}


class _Bar:
    """The rollout's callback: one tick of ``progress`` per step of the longest-running group."""

    def __init__(self, progress: Any):
        self.progress, self.k = progress, 0

    def __call__(self, step: Any) -> None:
        if step.k > self.k:
            self.progress.update(step.k - self.k)
            self.k = step.k


def simulate(spec: str, groups: Sequence[Group], steps: int, progress: Any = None,
             policy: Any = None) -> list[Rollout]:
    """Run ``steps`` control periods of controller ``spec`` on every group; one rollout per group.

    The policy is ``make_policy(spec, groups[0].config)`` (or ``policy``); the groups must agree on
    every parameter it is built from (``baselines.common.EnvParameters`` except the slots, which
    the policies read from the observation), else ``ValueError``.  Each group runs as the vector
    env of its config with ``max_steps = steps``.  ``progress``: a tqdm bar, advanced by one per
    step.
    """
    from agents.common.rollout import Group as EnvGroup
    from agents.common.rollout import rollout
    from agents.policies import make_policy

    if not groups:
        raise ValueError("simulate needs at least one group")
    ref = _policy_parameters(groups[0].config)
    for g in groups[1:]:
        if _policy_parameters(g.config) != ref:
            raise ValueError(f"groups must share the controller's parameters: {ref} vs "
                             f"{_policy_parameters(g.config)}")
    if policy is None:
        policy = make_policy(spec, groups[0].config)
    env_groups = [EnvGroup(_keywords(g.config, steps), list(g.seeds), _reset_options(g)) for g in groups]
    bar = _Bar(progress) if progress is not None else None
    episodes = rollout(policy, env_groups, callback=bar,
                       record=("formation_error", "relative_state", "leader_velocity", "follower_velocity"))
    if bar is not None and bar.k < steps:  # every group ended early: keep the bar honest
        progress.update(steps - bar.k)
    t = np.arange(steps + 1) * groups[0].config.dt
    out = []
    for g, ep in zip(groups, episodes):

        def cat(key: str, skip: int = 0, ep=ep) -> np.ndarray:  # (T(+1), B, N, ...)
            return np.moveaxis(ep[key][:, skip:], 1, 0)

        codes = ep.end_reason
        reason = np.where(codes == EndReason.TIME_LIMIT, EndReason.NONE, codes).astype(np.int64)
        out.append(Rollout(config=g.config, t=t, error=cat("formation_error"),
                           relative_state=cat("relative_state"), parent_velocity=cat("leader_velocity", 1),
                           applied=cat("follower_velocity", 1), end_reason=reason,
                           end_step=ep.steps.astype(np.int64)))
    return out
