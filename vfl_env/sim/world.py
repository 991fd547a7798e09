"""The batched world: a leader and N followers in each of B independent envs.

Pure numpy, shared by the single-agent env (B = N = 1), the vector env (B envs, N = 1) and the
multi-agent env (B = 1, N followers).  One step, for every env at once:

1. the leader's velocity is the maneuver's command at the current time; each follower applies its
   own (already clipped, physical) ``(v, w)``; dead followers stand still;
2. every robot moves on its exact arc for ``dt`` (:func:`~vfl_env.sim.kinematics.unicycle_step`);
3. each follower's camera measures its parent (:mod:`vfl_env.sim.sensing`), with noise drawn from
   counters (:mod:`vfl_env.sim.noise`) so that results do not depend on the batch;
4. rewards and terminations come from the exact relative states.

Reward of a follower: ``exp(-e / error_scale) - effort_weight * |a|^2``, with ``e = |p - p*|`` the
exact image-plane formation error and ``a`` the normalised action.  A follower terminates on
collision (``|p| < r_min``), on loss of sight (``|p| > r_max``), or when its parent has
terminated (``parent_lost``: it has no leader to follow); the episode truncates at ``horizon``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from vfl_env.sim import noise as rng_noise
from vfl_env.sim.camera import raw_radius_of_range
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.kinematics import follower_pose_from_relative, relative_state, unicycle_step
from vfl_env.sim.sensing import corrupt, measurement, raw_markers

__all__ = ["World", "Start", "StepResult", "sample_start", "observation_names", "observation_bounds",
           "info_arrays",
           "RESET_OPTIONS", "END_REASONS"]

RESET_OPTIONS = ("relative_state", "leader_pose")
END_REASONS = ("", "collision", "lost_sight", "parent_lost")


@dataclass(frozen=True)
class Start:
    """One env's start: leader pose (3,), follower poses (N, 3), maneuver params, noise key."""

    leader_pose: np.ndarray
    follower_poses: np.ndarray
    params: np.ndarray
    key: np.uint64


@dataclass(frozen=True)
class StepResult:
    """Per follower ``(B, N)`` arrays (``relative_state`` is ``(B, N, 3)``)."""

    relative_state: np.ndarray
    error: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    end_reason: np.ndarray
    applied: np.ndarray
    parent_velocity: np.ndarray
    visible: np.ndarray


def _check_options(options: dict | None, n: int) -> dict:
    options = {} if options is None else dict(options)
    unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
    if unknown:  # PettingZoo's own API test passes an unknown key, so this cannot be an error
        warnings.warn(f"reset option(s) {unknown} ignored; known: {list(RESET_OPTIONS)}", stacklevel=4)
    out = {}
    if options.get("relative_state") is not None:
        rel = np.asarray(options["relative_state"], dtype=float)
        if rel.shape not in ((3,), (n, 3)) or not np.all(np.isfinite(rel)):
            raise ValueError(
                f"options['relative_state'] must be finite (x1, x2, x3) or {n} such rows, "
                f"got {options['relative_state']!r}"
            )
        out["relative_state"] = np.broadcast_to(rel, (n, 3))
    if options.get("leader_pose") is not None:
        pose = np.asarray(options["leader_pose"], dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(
                f"options['leader_pose'] must be finite (x, y, theta), got {options['leader_pose']!r}"
            )
        out["leader_pose"] = pose
    return out


def sample_start(config: WorldConfig, rng: np.random.Generator, options: dict | None = None) -> Start:
    """Draw one env's start from ``rng`` (in a fixed order, whatever the env kind).

    ``options``: ``relative_state`` -- exact start ``(x1, x2, x3)`` (metres, radians) of every
    follower (one row for all, or N rows); ``leader_pose`` -- the leader's world ``(x, y, theta)``,
    default ``(0, 0, 0)``.  Without ``relative_state`` each follower starts at its slot plus a uniform
    offset of half-width ``start_spread`` (shrunk towards the slot until inside ``(r_min, r_max)``).
    """
    n = config.n_followers
    opts = _check_options(options, n)
    offset = rng.uniform(-1.0, 1.0, (n, 3)) * np.asarray(config.start_spread)
    params = config.maneuver.sample(rng)
    key = np.uint64(rng.integers(0, np.iinfo(np.int64).max))
    if "relative_state" in opts:
        rel = opts["relative_state"].copy()
        sep = np.linalg.norm(rel[:, :2], axis=-1) / config.zeta
        bad = np.flatnonzero((sep <= config.r_min) | (sep >= config.r_max))
        if bad.size:
            raise ValueError(
                f"options['relative_state'] row {int(bad[0])} has image separation {sep[bad[0]]:.3f}; "
                f"it must lie strictly between r_min={config.r_min} and r_max={config.r_max}"
            )
    else:
        slots = config.slots
        for _ in range(60):
            p = slots + offset[:, :2]
            sep = np.linalg.norm(p, axis=-1)
            bad = (sep <= config.r_min) | (sep >= config.r_max)
            if not bad.any():
                break
            offset[bad] *= 0.5
        rel = np.concatenate([config.zeta * (slots + offset[:, :2]), offset[:, 2:]], axis=-1)
    leader = opts.get("leader_pose", np.zeros(3))
    poses = np.zeros((n, 3))
    for i in config.order:
        parent = leader if config.parents[i] < 0 else poses[config.parents[i]]
        poses[i] = follower_pose_from_relative(parent, rel[i], config.delta)
    return Start(leader_pose=leader.copy(), follower_poses=poses, params=params, key=key)


def observation_names(config: WorldConfig) -> tuple[str, ...]:
    """Names of the observation entries, in order."""
    names = {
        "pose": ("p1", "p2", "phi"),
        "position": ("p1", "p2"),
        "panoramic": ("u_axle", "v_axle", "u_front", "v_front"),
    }[config.sensing]
    if config.leader_velocity == "known":
        names += ("v_leader", "w_leader")
    return names + ("p1_star", "p2_star")


def observation_bounds(config: WorldConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` float32 bounds of one follower's observation.

    ``p`` is bounded by ``100 r_max`` (sensing pulls any raw point back inside that range), raw image
    coordinates by the image of that range, ``phi`` by pi, the slot by ``r_max``, and a reported
    parent velocity by ``(10 v_max, 10 w_max)`` (a leader command beyond that is clipped to it).
    """
    far = 100.0 * config.r_max
    raw = float(raw_radius_of_range(far * config.zeta, config.zeta, config.xi))
    per = {"p1": far, "p2": far, "phi": np.pi, "v_leader": 10 * config.v_max,
           "w_leader": 10 * config.w_max, "u_axle": raw, "v_axle": raw, "u_front": raw, "v_front": raw,
           "p1_star": config.r_max, "p2_star": config.r_max}
    high = np.array([per[k] for k in observation_names(config)], dtype=np.float32)
    return -high, high


class World:
    """State of B envs with N followers each; see the module docstring for one step."""

    def __init__(self, config: WorldConfig, batch: int = 1):
        self.config = config
        self.batch = int(batch)
        b, n = self.batch, config.n_followers
        self.parent_index = np.asarray(config.parents) + 1  # index into poses (0 = leader)
        self.slots = config.slots
        self.poses = np.zeros((b, n + 1, 3))
        self.velocity = np.zeros((b, n + 1, 2))
        self.steps = np.zeros(b, dtype=np.int64)
        self.params = np.zeros((b, config.maneuver.n_params))
        self.keys = np.zeros(b, dtype=np.uint64)
        self.raw = np.zeros((b, n, 2, 2))
        self.seen = np.ones((b, n), dtype=bool)
        self.alive = np.ones((b, n), dtype=bool)
        self._noise_scale = config.noise_std / config.focal_px

    # ------------------------------------------------------------------ state
    def reset(self, rows: np.ndarray, starts: list[Start]) -> None:
        """Reset envs ``rows`` (indices) to ``starts`` and take each one's first measurement."""
        rows = np.asarray(rows, dtype=np.int64)
        if rows.size == 0:
            return
        self.poses[rows, 0] = np.stack([s.leader_pose for s in starts])
        self.poses[rows, 1:] = np.stack([s.follower_poses for s in starts])
        self.params[rows] = np.stack([s.params for s in starts]) if self.params.shape[1] else 0.0
        self.keys[rows] = np.array([s.key for s in starts], dtype=np.uint64)
        self.steps[rows] = 0
        self.velocity[rows] = 0.0
        self.alive[rows] = True
        self.raw[rows] = raw_markers(*self._sensing_args(rows))
        self._sense(rows, first=True)

    def time(self, rows=slice(None)) -> np.ndarray:
        return self.steps[rows] * self.config.dt

    def leader_command(self, rows=slice(None)) -> np.ndarray:
        """The maneuver's ``(v, w)`` at the current time, ``(b, 2)``."""
        v, w = self.config.maneuver.velocity(self.time(rows), self.params[rows])
        return np.stack([np.broadcast_to(v, np.shape(w)), w], axis=-1)

    def parent_velocity_now(self) -> np.ndarray:
        """What ``leader_velocity="known"`` reports, ``(B, N, 2)``: the leader's command for the
        coming step, or a follower parent's velocity over the step that just ended."""
        vel = self.velocity.copy()
        vel[:, 0] = self.leader_command()
        return vel[:, self.parent_index]

    def relative_states(self) -> np.ndarray:
        """Exact relative state of each follower to its parent, ``(B, N, 3)``."""
        return relative_state(self.poses[:, self.parent_index], self.poses[:, 1:], self.config.delta)

    def _sensing_args(self, rows):
        c = self.config
        return (self.poses[rows][:, self.parent_index], self.poses[rows, 1:], c.delta,
                c.marker_baseline, c.zeta, c.xi)

    def _sense(self, rows, first: bool = False) -> None:
        c = self.config
        b, n = len(rows), c.n_followers
        truth = raw_markers(*self._sensing_args(rows))
        base = (self.steps[rows][:, None, None] * n + np.arange(n)[None, :, None]) * 2 + np.arange(2)
        keys = self.keys[rows][:, None, None]
        seen = np.ones((b, n, 2), dtype=bool)
        if c.dropout > 0 and not first:
            seen = rng_noise.uniform(keys, base.astype(np.uint64) + np.uint64(1 << 50)) >= c.dropout
        if self._noise_scale > 0:
            counters = (base[..., None] * 2 + np.arange(2)).astype(np.uint64)
            eps = rng_noise.normal(keys[..., None], counters)
        else:
            eps = np.zeros((b, n, 2, 2))
        self.raw[rows] = corrupt(truth, self.raw[rows], eps, seen, self._noise_scale, c.zeta, c.xi, c.r_max)
        self.seen[rows] = seen.all(axis=-1)

    # ------------------------------------------------------------------- step
    def step(self, u: np.ndarray) -> StepResult:
        """Advance every env by ``dt`` with follower velocities ``u`` ``(B, N, 2)`` (physical units,
        already within the limits)."""
        c = self.config
        u = np.where(self.alive[..., None], u, 0.0)
        self.velocity[:, 0] = self.leader_command()
        self.velocity[:, 1:] = u
        self.poses = unicycle_step(self.poses, self.velocity[..., 0], self.velocity[..., 1], c.dt)
        self.steps += 1
        self._sense(np.arange(self.batch))
        rel = self.relative_states()
        p = rel[..., :2] / c.zeta
        sep = np.linalg.norm(p, axis=-1)
        error = np.linalg.norm(p - self.slots, axis=-1)
        a = u / np.array([c.v_max, c.w_max])
        reward = np.exp(-error / c.error_scale) - c.effort_weight * np.sum(a * a, axis=-1)
        reason = np.zeros(sep.shape, dtype=np.int8)
        reason[sep > c.r_max] = 2
        reason[sep < c.r_min] = 1
        reason[~self.alive] = 0
        for i in c.order:  # a parent that ended this step or earlier leaves its children blind
            j = c.parents[i]
            if j >= 0:
                orphan = self.alive[:, i] & (reason[:, i] == 0) & ((reason[:, j] > 0) | ~self.alive[:, j])
                reason[orphan, i] = 3
        terminated = reason > 0
        reward = np.where(self.alive, reward, 0.0)
        error = np.where(self.alive, error, np.nan)
        result = StepResult(
            relative_state=rel, error=error, reward=reward, terminated=terminated,
            truncated=np.broadcast_to((self.steps >= c.horizon)[:, None], terminated.shape) & self.alive
            & ~terminated,
            end_reason=reason, applied=u, parent_velocity=self.velocity[:, self.parent_index],
            visible=self.seen.copy(),
        )
        self.alive &= ~terminated
        return result

    # ------------------------------------------------------------ observation
    def observe(self) -> np.ndarray:
        """Every follower's observation, ``(B, N, D)`` float32 (see :func:`observation_names`)."""
        c = self.config
        parts = []
        if c.sensing == "panoramic":
            parts.append(self.raw.reshape(self.batch, c.n_followers, 4))
        else:
            p, phi = measurement(self.raw, c.xi)
            parts.append(p)
            if c.sensing == "pose":
                parts.append(phi[..., None])
        if c.leader_velocity == "known":
            limit = np.array([10 * c.v_max, 10 * c.w_max])
            parts.append(np.clip(self.parent_velocity_now(), -limit, limit))
        parts.append(np.broadcast_to(self.slots, (self.batch,) + self.slots.shape))
        return np.concatenate(parts, axis=-1).astype(np.float32)


def info_arrays(world: World, result: StepResult | None = None) -> dict[str, np.ndarray]:
    """Ground truth for metrics and tests, ``(B, N, ...)`` per key (never for policies).

    ``leader_pose`` is each follower's *parent* pose (the leader for the single-agent env).
    Without ``result`` (at reset) the velocities are zero and ``end_reason`` is empty.
    """
    rel = world.relative_states() if result is None else result.relative_state
    b, n = rel.shape[:2]
    p = rel[..., :2] / world.config.zeta
    error = np.linalg.norm(p - world.slots, axis=-1) if result is None else result.error
    zeros = np.zeros((b, n, 2))
    reason = np.zeros((b, n), dtype=np.int8) if result is None else result.end_reason
    return {
        "leader_pose": world.poses[:, world.parent_index].copy(),
        "follower_pose": world.poses[:, 1:].copy(),
        "leader_velocity": zeros if result is None else result.parent_velocity.copy(),
        "follower_velocity": zeros if result is None else result.applied.copy(),
        "relative_state": rel.copy(),
        "formation_error": np.asarray(error, dtype=float).copy(),
        "visible": world.seen.copy() if result is None else result.visible,
        "end_reason": np.asarray(END_REASONS, dtype=object)[reason],
    }
