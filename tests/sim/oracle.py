"""The step kernel's test oracle: the same world, written with the vectorised numpy functions.

Nothing here is on the hot path.  :func:`start` and :func:`step` redo what ``kernel.reset`` and
``kernel.step`` do, from ``vfl_env.sim``'s numpy modules (kinematics, camera, sensing, noise,
maneuvers), so that the tests compare the two.  The reality gap is written here from its
definitions (docs/model.md), not from the kernel's loops: the latency keeps every frame of the
episode and picks the newest that has arrived, the true camera is placed at its own ``delta``, the
lag is the recursion of its definition.  No autoresets (one episode per env).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vfl_env.sim import noise
from vfl_env.sim.actions import action_to_velocity
from vfl_env.sim.camera import project, raw_radius_of_range
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.kinematics import camera_position, follower_pose_from_relative, relative_state, unicycle_step
from vfl_env.sim.sensing import corrupt, markers_world, measurement, raw_markers

D_GAP = 1 << 62  # the first counter of the reality gap's draws (kernel.D_STEP, kernel.D_EPISODE)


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
    true: np.ndarray | None = None  # (B, N, 5) true xi, zeta, delta, baseline, focal_px
    act: np.ndarray | None = None  # (B, N, 2) actuator state
    frames: list | None = None  # every frame of the episode, (B, N, 2, 2) each
    arrival: list | None = None  # the step each frame arrives, (B, N) each
    delayed: np.ndarray | None = None  # (B, N, 2, 2) the frame the follower observes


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
              seen=np.ones((b, n), bool), alive=np.ones((b, n), bool), act=np.zeros((b, n, 2)),
              frames=[], arrival=[])
    if c.calibration_error > 0:
        s.true = true_cameras(c, episode_keys)
    sense(c, s, first=True)
    return s


def true_cameras(c: WorldConfig, episode_keys: np.ndarray) -> np.ndarray:
    """``(B, N, 5)`` every follower's true (xi, zeta, delta, parent's marker baseline, focal_px):
    uniform within +-e of the nominal, draw ``D_GAP + 8 r + d`` of the episode key (robot r)."""
    e, n = c.calibration_error, c.n_followers
    robots = np.arange(n + 1)
    u = noise.uniform(episode_keys[:, None, None], D_GAP + 8 * robots[None, :, None] + np.arange(5))
    f = 1 + e * (2 * u - 1)  # (B, N + 1, 5): each robot's factors
    cam = f[:, 1:]
    base = f[:, np.asarray(c.parents) + 1, 4]  # the parent's markers
    return np.stack([np.clip(c.xi * cam[..., 0], 0, 1), c.zeta * cam[..., 1], c.delta * cam[..., 2],
                     c.marker_baseline * base, c.focal_px * cam[..., 3]], -1)


def raw_true(c: WorldConfig, s: State, parents: np.ndarray) -> np.ndarray:
    """What the true cameras see, read with the nominal focal length, ``(B, N, 2, 2)``."""
    xi, zeta, delta, base, focal = (s.true[..., j] for j in range(5))
    world = markers_world(parents, base[..., None])  # (B, N, 2, 2)
    diff = world - camera_position(s.poses[:, 1:], delta[..., None])[..., None, :]
    th = s.poses[:, 1:, 2][..., None]
    q_xy = np.stack([np.cos(th) * diff[..., 0] + np.sin(th) * diff[..., 1],
                     -np.sin(th) * diff[..., 0] + np.cos(th) * diff[..., 1]], -1)
    q = np.concatenate([q_xy, np.broadcast_to(-zeta[..., None, None], q_xy.shape[:-1] + (1,))], -1)
    return project(q, xi[..., None]) * (focal / c.focal_px)[..., None, None]


def sense(c: WorldConfig, s: State, first: bool = False) -> None:
    """The cameras' measurements at step ``s.steps`` (noise from ``normal_pair``, dropout from
    ``uniform_pair``, on the counters documented in ``vfl_env.sim.kernel``)."""
    b, n = s.alive.shape
    parents = s.poses[:, np.asarray(c.parents) + 1]
    if s.true is None:
        truth = raw_markers(parents, s.poses[:, 1:], c.delta, c.marker_baseline, c.zeta, c.xi)
    else:
        truth = raw_true(c, s, parents)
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
    if s.true is not None:  # corrupt() clips any raw point past the limit (the kernel: when noisy or so)
        limit = raw_radius_of_range(100.0 * c.r_max * c.zeta, c.zeta, c.xi)
        assert np.all(np.linalg.norm(s.raw, axis=-1) <= limit * (1 + 1e-12))
    delay(c, s, first)


def delay(c: WorldConfig, s: State, first: bool) -> None:
    """Latency: frame k arrives at ``k + L + j_k`` (``j_k`` uniform in 0..J from draw
    ``D_GAP + 4 (k N + i) + 2`` of the noise key; the reset frame at once); the follower observes
    the newest frame that has arrived."""
    b, n = s.alive.shape
    k = int(s.steps[0])
    assert np.all(s.steps == k)
    s.frames.append(s.raw.copy())
    if first:
        arrival = np.zeros((b, n))
    else:
        h = noise.hash64(s.keys[:, None], D_GAP + 4 * (k * n + np.arange(n))[None, :] + 2)
        j = np.floor((h >> np.uint64(32)).astype(float) / 2**32 * (c.latency_jitter + 1))
        arrival = k + c.latency_steps + (j if c.latency_jitter else 0 * j)
    s.arrival.append(arrival)
    arrived = np.stack(s.arrival) <= k  # (k + 1, B, N)
    newest = k - np.argmax(arrived[::-1], axis=0)  # the last frame index that has arrived
    frames = np.stack(s.frames)
    s.delayed = np.take_along_axis(frames, newest[None, ..., None, None], axis=0)[0]


def step(c: WorldConfig, s: State, action: np.ndarray, horizon: int | None = None) -> dict:
    """One step; returns the per-follower results and the observation."""
    horizon = c.horizon if horizon is None else horizon
    t = s.steps * c.dt
    v, w = c.maneuver.velocity(t, s.params)
    u = np.where(s.alive[..., None], action_to_velocity(action, c.v_max, c.w_max), 0.0)
    applied = u.copy()
    tau, acc, sigma = np.array(c.actuator_tau), np.array(c.accel_max), np.array(c.slip_std)
    if np.any(tau > 0) or np.any(acc > 0):
        lag = np.where(tau > 0, np.exp(-c.dt / np.where(tau > 0, tau, 1.0)), 0.0)  # 0 where tau = 0
        lagged = lag * s.act + (1 - lag) * u
        limit = np.where(acc > 0, acc * c.dt, np.inf)
        applied = np.where(s.alive[..., None], np.clip(lagged, s.act - limit, s.act + limit), 0.0)
        s.act = applied.copy()
    if np.any(sigma > 0):
        n = s.alive.shape[1]
        counters = D_GAP + 4 * ((s.steps[:, None] + 1) * n + np.arange(n)[None, :])
        slip = noise.normal(s.keys[:, None, None], counters[..., None] + np.arange(2))
        applied = applied * (1 + sigma * slip)
    s.velocity = np.concatenate([np.stack([v, w], -1)[:, None], applied], axis=1)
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
        parts.append(s.delayed.reshape(b, n, 4))
    else:
        p, phi = measurement(s.delayed, c.xi)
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
