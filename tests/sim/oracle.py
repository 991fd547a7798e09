"""The step kernel's test oracle: the same world, written with the vectorised numpy functions.

Nothing here is on the hot path.  :func:`start` and :func:`step` redo what ``kernel.reset`` and
``kernel.step`` do, from ``vfl_env.sim``'s numpy modules (kinematics, camera, sensing, noise,
maneuvers), so that the tests compare the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vfl_env.sim import noise
from vfl_env.sim.actions import action_to_velocity
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.kinematics import follower_pose_from_relative, relative_state, unicycle_step
from vfl_env.sim.sensing import corrupt, measurement, raw_markers


@dataclass
class State:
    poses: np.ndarray  # (B, N + 1, 3)
    velocity: np.ndarray  # (B, N + 1, 2)
    steps: np.ndarray  # (B,)
    params: np.ndarray  # (B, P)
    keys: np.ndarray  # (B,) uint64
    raw: np.ndarray  # (B, N, 2, 2)
    seen: np.ndarray  # (B, N)
    alive: np.ndarray  # (B, N)


def start(c: WorldConfig, episode_keys: np.ndarray, relative_state_in=None) -> State:
    """Episode starts from episode keys ``(B,)``, as documented in ``kernel.reset``."""
    b, n = episode_keys.size, c.n_followers
    ke = episode_keys[:, None]
    if relative_state_in is None:
        u = noise.uniform(ke, 1 + np.arange(3 * n)[None, :]).reshape(b, n, 3)
        offset = (2 * u - 1) * np.asarray(c.start_spread)
        slots = c.slots
        for _ in range(60):
            sep = np.linalg.norm(slots + offset[..., :2], axis=-1)
            bad = (sep <= c.r_min) | (sep >= c.r_max)
            if not bad.any():
                break
            offset[bad] *= 0.5
        rel = np.concatenate([c.zeta * (slots + offset[..., :2]), offset[..., 2:]], axis=-1)
    else:
        rel = np.broadcast_to(relative_state_in, (b, n, 3))
    poses = np.zeros((b, n + 1, 3))
    for i in c.order:
        poses[:, i + 1] = follower_pose_from_relative(poses[:, c.parents[i] + 1], rel[:, i], c.delta)
    m = c.maneuver
    params = m.params_from_uniforms(noise.uniform(ke, 1 + 3 * n + np.arange(m.n_draws)[None, :]))
    keys = noise.hash64(episode_keys, 0)
    s = State(poses=poses, velocity=np.zeros((b, n + 1, 2)), steps=np.zeros(b, dtype=np.int64),
              params=params.reshape(b, m.n_params), keys=keys, raw=np.zeros((b, n, 2, 2)),
              seen=np.ones((b, n), bool), alive=np.ones((b, n), bool))
    sense(c, s, first=True)
    return s


def sense(c: WorldConfig, s: State, first: bool = False) -> None:
    """The cameras' measurements at step ``s.steps`` (noise from ``normal_pair``, dropout from
    ``uniform_pair``, on the counters documented in ``vfl_env.sim.kernel``)."""
    b, n = s.alive.shape
    parents = s.poses[:, np.asarray(c.parents) + 1]
    truth = raw_markers(parents, s.poses[:, 1:], c.delta, c.marker_baseline, c.zeta, c.xi)
    base = (s.steps[:, None] * n + np.arange(n)[None, :]) * 4
    keys = s.keys[:, None, None]
    eps = noise.normal_pair(keys, base[..., None] + np.arange(2))
    seen = np.ones((b, n, 2), bool)
    if c.dropout > 0 and not first:
        seen = noise.uniform_pair(s.keys[:, None], base + 2) >= c.dropout
    scale = c.noise_std / c.focal_px
    held = truth if first else s.raw
    s.raw = corrupt(truth, held, eps if scale > 0 else 0 * eps, seen, scale, c.zeta, c.xi, c.r_max)
    s.seen = seen.all(axis=-1)


def step(c: WorldConfig, s: State, action: np.ndarray, horizon: int | None = None) -> dict:
    """One step; returns the per-follower results and the observation."""
    horizon = c.horizon if horizon is None else horizon
    t = s.steps * c.dt
    v, w = c.maneuver.velocity(t, s.params)
    u = np.where(s.alive[..., None], action_to_velocity(action, c.v_max, c.w_max), 0.0)
    s.velocity = np.concatenate([np.stack([v, w], -1)[:, None], u], axis=1)
    s.poses = unicycle_step(s.poses, s.velocity[..., 0], s.velocity[..., 1], c.dt)
    s.steps = s.steps + 1
    sense(c, s)
    pidx = np.asarray(c.parents) + 1
    rel = relative_state(s.poses[:, pidx], s.poses[:, 1:], c.delta)
    p = rel[..., :2] / c.zeta
    sep = np.linalg.norm(p, axis=-1)
    error = np.linalg.norm(p - c.slots, axis=-1)
    a = u / np.array([c.v_max, c.w_max])
    reward = np.exp(-error / c.error_scale) - c.effort_weight * np.sum(a * a, axis=-1)
    reason = np.zeros(sep.shape, dtype=np.int64)
    reason[sep > c.r_max] = 2
    reason[sep < c.r_min] = 1
    reason[~s.alive] = 0
    for i in c.order:
        j = c.parents[i]
        if j >= 0:
            orphan = s.alive[:, i] & (reason[:, i] == 0) & ((reason[:, j] > 0) | ~s.alive[:, j])
            reason[orphan, i] = 3
    ended = reason > 0
    reason[s.alive & ~ended & (s.steps >= horizon)[:, None]] = 4
    out = {"relative_state": rel, "error": np.where(s.alive, error, np.nan),
           "reward": np.where(s.alive, reward, 0.0), "reason": reason}
    s.alive = s.alive & ~ended
    out["obs"] = observe(c, s)
    return out


def observe(c: WorldConfig, s: State) -> np.ndarray:
    b, n = s.alive.shape
    parts = []
    if c.sensing == "panoramic":
        parts.append(s.raw.reshape(b, n, 4))
    else:
        p, phi = measurement(s.raw, c.xi)
        parts.append(p)
        if c.sensing == "pose":
            parts.append(phi[..., None])
    if c.leader_velocity == "known":
        v, w = c.maneuver.velocity(s.steps * c.dt, s.params)
        vel = s.velocity.copy()
        vel[:, 0] = np.stack([v, w], -1)
        limit = np.array([10 * c.v_max, 10 * c.w_max])
        parts.append(np.clip(vel[:, np.asarray(c.parents) + 1], -limit, limit))
    parts.append(np.broadcast_to(c.slots, (b, n, 2)))
    return np.concatenate(parts, axis=-1).astype(np.float32)
