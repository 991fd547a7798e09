"""Batched closed-loop runs on the simulator, one policy instance predicting for every env at once.

The claims need many runs that differ only in their start, their leader maneuver's parameters or
their noise level.  :func:`simulate` runs them together: each :class:`Group` is one
:class:`vfl_env.sim.World` (one config, B envs with N followers each; every env its own start and
seed), and all groups advance in lockstep, their observations stacked into a single ``predict``
call of one policy (``agents.policies.make_policy(spec, config)``), so that a sweep costs about
as much as one run.  This is the loop of the vector env (``FollowTheLeaderVectorEnv``) without
its autoreset: the same counter-based streams (``World.seed`` with each env's seed, episode 0),
the same ``World.step``, hence the same trajectories (``tests/agents/paper/test_claims.py`` checks
it), but every env starts where it is told and a terminated follower stays terminated.

:class:`Mixture` lets envs of one group drive different maneuvers (e.g. one turn rate each).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.common import EnvParameters
from vfl_env.sim.actions import check_action
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.maneuvers import Maneuver, make_maneuver
from vfl_env.sim.world import World

__all__ = ["CONTROLLERS", "env_keywords", "slot_error", "Mixture", "Group", "Rollout",
           "simulate"]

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
        index = np.rint(p[..., 0]).astype(int)
        v, w = np.zeros(t.shape), np.zeros(t.shape)
        for k, m in enumerate(self.maneuvers):
            sel = index == k
            if sel.any():
                v[sel], w[sel] = m.velocity(t[sel], p[sel][..., 1 : 1 + m.n_params])
        return v, w

    def __repr__(self) -> str:
        return f"Mixture({list(self.maneuvers)!r})"


@dataclass(frozen=True)
class Group:
    """B envs of one config: the start ``relative_state`` of every follower ``(B, N, 3)`` or
    ``(B, 3)`` (x1, x2 in metres, x3 in rad), a seed per env (its noise and maneuver draws), and
    optionally the maneuver parameters ``(B, n_params)`` (else drawn by the maneuver)."""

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

    ``error`` is NaN after a follower's termination; ``end_reason`` is the
    :class:`~vfl_env.sim.end_reason.EndReason` code: ``NONE`` for a follower that lasted the run,
    else ``COLLISION``, ``LOST_SIGHT`` or ``PARENT_LOST``, and ``end_step`` the step it ended in
    (``steps`` if it did not).
    """

    config: WorldConfig
    t: np.ndarray  #: (T + 1,) s
    error: np.ndarray  #: (T + 1, B, N) image-plane |p - p*|
    relative_state: np.ndarray  #: (T + 1, B, N, 3) exact (x1, x2, x3)
    parent_velocity: np.ndarray  #: (T, B, N, 2) the parent's (v, w) over each step
    applied: np.ndarray  #: (T, B, N, 2) the follower's applied (v, w)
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


def _start(group: Group, world: World) -> None:
    """Every env of ``group`` at its given start, its seed's episode 0 (noise and maneuver draws)."""
    c = group.config
    rel = np.asarray(group.relative_state, dtype=float)
    rel = np.broadcast_to(rel[:, None] if rel.ndim == 2 else rel, (group.batch, c.n_followers, 3))
    if group.params is not None and np.shape(group.params) != (group.batch, c.maneuver.n_params):
        raise ValueError(f"params must have shape ({group.batch}, {c.maneuver.n_params}), "
                         f"got {np.shape(group.params)}")
    rows = np.arange(group.batch)
    world.seed(rows, [int(s) for s in group.seeds])
    world.reset(rows, relative_state=rel, params=group.params)


def simulate(spec: str, groups: Sequence[Group], steps: int, progress: Any = None,
             policy: Any = None) -> list[Rollout]:
    """Run ``steps`` control periods of controller ``spec`` on every group; one rollout per group.

    The policy is ``make_policy(spec, groups[0].config)`` (or ``policy``); the groups must agree on
    every parameter it is built from (``baselines.common.EnvParameters`` except the slots, which
    the policies read from the observation), else ``ValueError``.  ``progress``: a tqdm bar,
    advanced by one per step.
    """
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
    worlds = []
    for g in groups:
        w = World(g.config, batch=g.batch)
        _start(g, w)
        worlds.append(w)
    shapes = [(g.batch, g.config.n_followers) for g in groups]
    sizes = [b * n for b, n in shapes]
    cuts = np.cumsum(sizes)[:-1]
    error = [np.full((steps + 1, *s), np.nan) for s in shapes]
    rel = [np.full((steps + 1, *s, 3), np.nan) for s in shapes]
    parent_v = [np.zeros((steps, *s, 2)) for s in shapes]
    applied = [np.zeros((steps, *s, 2)) for s in shapes]
    reason = [np.zeros(s, dtype=np.int64) for s in shapes]
    end_step = [np.full(s, steps, dtype=np.int64) for s in shapes]
    for j, w in enumerate(worlds):
        error[j][0], rel[j][0] = w.error, w.relative_state
    c0 = groups[0].config
    state = None
    for k in range(steps):
        obs = np.concatenate([w.observe().reshape(n, -1) for w, n in zip(worlds, sizes)])
        action, state = policy.predict(obs, state=state, episode_start=k == 0)
        a = check_action(action, (obs.shape[0], 2), name="policy action")
        for j, (w, a_j) in enumerate(zip(worlds, np.split(a, cuts))):
            alive = w.alive.copy()
            w.step(a_j.reshape(*shapes[j], 2), horizon=steps + 1)  # no truncation inside the run
            error[j][k + 1] = w.error
            rel[j][k + 1] = np.where(alive[..., None], w.relative_state, np.nan)
            parent_v[j][k] = w.parent_velocity
            applied[j][k] = w.applied
            ended = alive & w.terminated
            reason[j][ended] = w.reason[ended]
            end_step[j][ended] = k + 1
        if progress is not None:
            progress.update(1)
    t = np.arange(steps + 1) * c0.dt
    return [Rollout(config=g.config, t=t, error=error[j], relative_state=rel[j],
                    parent_velocity=parent_v[j], applied=applied[j],
                    end_reason=reason[j], end_step=end_step[j])
            for j, g in enumerate(groups)]
