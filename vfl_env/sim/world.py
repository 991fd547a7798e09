"""The batched world: a leader and N followers in each of B independent envs.

Shared by every env kind: the single-agent env (B = N = 1), the vector env (B envs, N = 1), the
multi-agent env (B = 1, N followers) and the batched formation env (B x N).  The state lives in
preallocated arrays (struct of arrays) and one call of the fused step kernel
(:mod:`vfl_env.sim.kernel`, compiled by numba) advances every env:

1. the leader's velocity is the maneuver's command at the current time; each follower applies its
   own normalised action, clipped to [-1, 1] and scaled by ``(v_max, w_max)``; ended followers
   stand still;
2. every robot moves on its exact arc for ``dt``;
3. each follower's camera measures its parent's two markers, with noise and dropout drawn from
   counters, so that results do not depend on the batch;
4. rewards and end reasons (:class:`~vfl_env.sim.end_reason.EndReason`) come from the exact
   relative states; a follower whose parent ended is ``PARENT_LOST``; the rest is ``TIME_LIMIT``
   (truncated) at ``horizon``.

Reward of a follower: ``exp(-e / error_scale) - effort_weight * |a|^2``, with ``e = |p - p*|`` the
exact image-plane formation error and ``a`` the clipped normalised action.

The reality gap (config keywords, each off by default; ``docs/model.md``): in 1, the command goes
through the actuators' lag and slew limits (state ``World.actuator``) and the slip before the robot
moves; in 3, the camera is the episode's true one (``World.true_camera``) and the observation is
made from an earlier frame (``World.ring``).  With every option off, :func:`kernel.step` runs,
otherwise :func:`kernel.step_gap` (the same body, with the gap's branches).

Randomness (counter-based, no generator state): :meth:`World.seed` gives env ``b`` a stream key
(``mix(seed ^ salt)``, or a random one), and every :meth:`World.reset` of that env starts its next
episode ``e`` (0, 1, ...) from the episode key ``hash64(key, e)``: the start offsets, the
maneuver's parameters and the noise key are fixed draws of it (see :func:`kernel.reset`).  So
an env's episodes are the same whether it runs alone or in a batch, and whichever rows reset.

(Over ~400 lines: the World is one job: its buffers, the kernel arguments built once from them, and
the named reads the env kinds use.)
"""

from __future__ import annotations

import contextlib
import math
import warnings

import numpy as np

from vfl_env.sim import kernel
from vfl_env.sim import noise as rng_noise
from vfl_env.sim.camera import raw_radius_of_range
from vfl_env.sim.config import WorldConfig
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.jit import ENABLED as JIT_ENABLED
from vfl_env.sim.jit import THREADS
from vfl_env.sim.maneuvers import MANEUVERS
from vfl_env.sim.validate import ResetNeeded, as_floats, check_agents, check_options, check_pose

__all__ = ["World", "observation_names", "observation_bounds", "info_arrays", "reset_options",
           "RESET_OPTIONS", "INFO_KEYS"]

RESET_OPTIONS = ("relative_state", "leader_pose", "params")
INFO_KEYS = ("leader_pose", "follower_pose", "leader_velocity", "follower_velocity", "relative_state",
             "formation_error", "visible", "end_reason")
_NONE, _TIME_LIMIT = int(EndReason.NONE), int(EndReason.TIME_LIMIT)  # the codes between terminate
_SENSING = {"pose": kernel.S_POSE, "position": kernel.S_POSITION, "panoramic": kernel.S_PANORAMIC}
_KERNEL_TYPES = tuple(MANEUVERS.values())


def reset_options(options: dict | None) -> dict:
    """The World.reset keywords of a reset ``options`` dict (unknown keys warn: PettingZoo's own
    API test passes one, so it cannot be an error).

    ``relative_state``: exact start ``(x1, x2, x3)`` (metres, radians) of every follower (one row
    for all, or N rows); ``leader_pose``: the leader's world ``(x, y, theta)``, default ``(0, 0, 0)``;
    ``params``: the maneuver's per-episode parameters ``(n_params,)`` (or one row per env reset)
    instead of the episode's draw (the start and the noise stay the seed's).
    """
    options = check_options(options, RESET_OPTIONS)
    unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
    if unknown:
        warnings.warn(f"reset option(s) {unknown} ignored; known: {list(RESET_OPTIONS)}", stacklevel=3)
    return {k: options[k] for k in RESET_OPTIONS if options.get(k) is not None}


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



class NonFiniteActions(ValueError):
    """A NaN or inf in the action buffer (the envs re-raise it naming their own argument)."""

class World:
    """State of B envs with N followers each; see the module docstring for one step.

    Arrays (read them, do not resize them): ``poses (B, N+1, 3)`` (robot 0 the leader),
    ``heading (B, N+1, 2)`` (cos and sin of each pose's heading), ``velocity (B, N+1, 2)`` (held
    over the last step), ``steps (B,)``, ``params (B, P)``,
    ``keys (B,)`` (the episode's noise key), ``raw (B, N, 2, 2)`` (measured raw image of both
    markers, the frame taken in the last step), ``seen (B, N)``, ``alive (B, N)``, ``reason (B, N)``
    (EndReason codes of the last step), ``truth (B, N, kernel.T_SIZE)`` and ``obs (B, N, D)``;
    ``action (B, N, 2)`` is the input buffer of :meth:`step`.  The reality gap's state: ``gap (B, N,
    kernel.G_SIZE)`` (actuator state, true camera) and ``ring`` (the latency's frames, ``(B, N, L +
    J + 1, kernel.R_SIZE)`` float32, or a dummy ``(1, 1, 1, 5)`` without latency).  The properties
    below are views of ``truth`` and ``gap``.
    """

    def __init__(self, config: WorldConfig, batch: int = 1):
        """(Over ~60 lines: the config's constants laid out for the kernel and the state buffers
        allocated, once, in the order the kernel's arguments name them.)"""
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
        check_agents(config.n_followers, batch)  # before any allocation
        c = config
        self.config = c
        self.batch = b = int(batch)
        n = c.n_followers
        self.parents = np.asarray(c.parents, dtype=np.int64)
        self.parent_index = self.parents + 1  # index into poses (0 = leader)
        self.order = np.asarray(c.order, dtype=np.int64)
        self.slots = np.ascontiguousarray(c.slots, dtype=float)
        self.horizon = c.horizon
        self._topo = np.ascontiguousarray(np.stack([self.parents, self.order]))
        m = c.maneuver
        self._kind = m.kernel_kind if type(m) in _KERNEL_TYPES else kernel.K_PYTHON
        consts = m.kernel_constants() if self._kind >= 0 else ()
        static = np.zeros(kernel.M_BASE + len(consts))
        self._gap_static(static)
        static[[kernel.C_DT, kernel.C_DELTA, kernel.C_BASELINE, kernel.C_ZETA, kernel.C_XI]] = (
            c.dt, c.delta, c.marker_baseline, c.zeta, c.xi)
        static[[kernel.C_NOISE, kernel.C_DROPOUT, kernel.C_RMIN, kernel.C_RMAX]] = (
            c.noise_std / c.focal_px, c.dropout, c.r_min, c.r_max)
        static[[kernel.C_VMAX, kernel.C_WMAX, kernel.C_ESCALE, kernel.C_EFFORT]] = (
            c.v_max, c.w_max, c.error_scale, c.effort_weight)
        static[kernel.C_LIMIT] = raw_radius_of_range(100.0 * c.r_max * c.zeta, c.zeta, c.xi)
        static[[kernel.C_SX, kernel.C_SY, kernel.C_STH]] = c.start_spread
        static[kernel.M_BASE:] = consts
        self._static = static
        self._sensing = _SENSING[c.sensing]
        self._known = c.leader_velocity == "known"
        self._dim = len(observation_names(c))
        self._draws = 1 + 3 * n + np.arange(m.n_draws, dtype=np.int64)  # the maneuver's counters
        #: whether observations are delayed (``latency_steps`` or ``latency_jitter`` > 0)
        self.delayed = c.latency_steps + c.latency_jitter > 0
        #: whether each episode draws a true camera (``calibration_error`` > 0; ``info`` has ``true_camera``)
        self.calibrated = c.calibration_error > 0
        self.gap = np.zeros((b, n, kernel.G_SIZE))  # the reality gap's state (see kernel.G_*)
        self.gap[..., kernel.G_TRUE:kernel.G_TRUE + 6] = (c.xi, c.zeta, c.delta, c.marker_baseline,
                                                          c.focal_px, 1.0)
        ring = (b, n, c.latency_steps + c.latency_jitter + 1, kernel.R_SIZE) if self.delayed else (1, 1, 1, 5)
        self.ring = np.zeros(ring, dtype=np.float32)  # the latency's frames (see kernel.R_*)
        # which kernel steps this world: flags, not the function, so that a World pickles and a saved
        # state restores into a live one attribute by attribute (agents.training.checkpoints)
        self._gap_on = bool(any(self._gap_entries(c)[k] for k in kernel.C_GAP))
        self.poses = np.zeros((b, n + 1, 3))
        self.heading = np.zeros((b, n + 1, 2))  # (cos, sin) of each heading, kept by the kernel
        self.velocity = np.zeros((b, n + 1, 2))
        self.steps = np.zeros(b, dtype=np.int64)
        self.params = np.zeros((b, m.n_params))
        self.keys = np.zeros(b, dtype=np.uint64)
        self.raw = np.zeros((b, n, 2, 2))
        self.seen = np.ones((b, n), dtype=bool)
        self.alive = np.ones((b, n), dtype=bool)
        self.cmd = np.zeros((b, 2))
        self.truth = np.zeros((b, n, kernel.T_SIZE))
        self.reason = np.zeros((b, n), dtype=np.int64)
        self.obs = np.zeros((b, n, self._dim), dtype=np.float32)
        self.action = np.zeros((b, n, 2))
        self.stream_keys = np.zeros(b, dtype=np.uint64)  # per env, from its seed
        self.episodes = np.full(b, -1, dtype=np.int64)  # the episode counter of each stream
        self._keyed = np.zeros(b, dtype=bool)
        self._ready = False  # every env reset at least once (step() refuses to run before)
        self._no_rel = np.zeros((0, n, 3))
        self._bind()

    #: attributes that refer to the arrays above (views, the kernel's argument tuple): rebuilt from
    #: them, never saved or restored (a pickled World, or a checkpoint restored into a live one
    #: attribute by attribute, would otherwise step arrays the World no longer reads)
    _derived = ("_reward", "_args", "_quiet")

    def _bind(self) -> None:
        self._reward = self.truth[..., kernel.T_REWARD]  # a view, made once (the envs read it per step)
        # the kernel's first arguments (kernel.STATE, kernel.MODEL), built once: the arrays are never
        # reallocated
        model = {"topo": self._topo, "slots": self.slots, "static": self._static, "kind": self._kind,
                 "sensing": self._sensing, "known": self._known}
        self._args = tuple(getattr(self, k) for k in kernel.STATE) + tuple(model[k] for k in kernel.MODEL)
        self._quiet = contextlib.nullcontext if JIT_ENABLED else _quiet_overflow

    def __getstate__(self) -> dict:
        return {k: v for k, v in vars(self).items() if k not in self._derived}

    def __setstate__(self, state: dict) -> None:
        vars(self).update(state)
        self._bind()

    @staticmethod
    def _gap_entries(c: WorldConfig) -> dict[int, float]:
        """The reality gap's ``static`` entries (all 0 when every option is off)."""
        lag = [math.exp(-c.dt / tau) if tau > 0 else 0.0 for tau in c.actuator_tau]
        gain = [-math.expm1(-c.dt / tau) if tau > 0 else 1.0 for tau in c.actuator_tau]
        return {kernel.C_LAT: c.latency_steps, kernel.C_JIT: c.latency_jitter,
                kernel.C_LAG_V: lag[0], kernel.C_LAG_W: lag[1], kernel.C_GAIN_V: gain[0],
                kernel.C_GAIN_W: gain[1], kernel.C_ACC_V: c.accel_max[0] * c.dt,
                kernel.C_ACC_W: c.accel_max[1] * c.dt, kernel.C_SLIP_V: c.slip_std[0],
                kernel.C_SLIP_W: c.slip_std[1], kernel.C_CALIB: c.calibration_error,
                kernel.C_FOCAL: c.focal_px}

    def _gap_static(self, static: np.ndarray) -> None:
        for index, value in self._gap_entries(self.config).items():
            static[index] = value

    # ----------------------------------------------------------------- seeding
    def seed(self, rows, seeds, rng: np.random.Generator | None = None) -> None:
        """Start the streams of envs ``rows`` (the next :meth:`reset` gives episode 0).

        ``seeds``: one entry per row, an integer >= 0 (key ``noise.seed_key(seed)``: the same seed gives the
        same episodes in any env kind) or None, which keeps a seeded stream going, or gives a
        never-seeded env a random key from ``rng`` (default: fresh OS entropy).
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        seeds = list(seeds)
        if len(seeds) != rows.size:
            raise ValueError(f"seeds must have one entry per row ({rows.size}), got {len(seeds)}")
        for r, s in zip(rows, seeds):
            if s is None:
                if self._keyed[r]:
                    continue
                gen = rng if rng is not None else np.random.default_rng()
                self.stream_keys[r] = np.uint64(gen.integers(0, 2**63 - 1, dtype=np.int64))
            else:
                if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                    raise ValueError(f"seed must be None or an integer >= 0, got {s!r}")
                self.stream_keys[r] = rng_noise.seed_key(int(s) & 0xFFFFFFFFFFFFFFFF)
            self.episodes[r] = -1
            self._keyed[r] = True

    # ------------------------------------------------------------------- reset
    def reset(self, rows, relative_state=None, leader_pose=None, params=None) -> None:
        """Start the next episode of envs ``rows`` and take each one's first measurement.

        ``relative_state``: exact starts, broadcast to ``(R, N, 3)``; ``leader_pose``: broadcast to
        ``(R, 3)`` (default the origin, heading +x); ``params``: the maneuver's parameters ``(P,)``
        or ``(R, P)`` instead of drawing them (every other draw of the episode, its start offsets and
        noise key, stays what it is without them).  Bad values raise ``ValueError`` before anything
        changes.
        """
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if rows.size == 0:
            return
        c, r = self.config, rows.size
        if params is not None:
            params = self._check_params(params, r)
        rel = self._no_rel if relative_state is None else self._check_relative_state(relative_state, r)
        leader = np.zeros((r, 3))
        if leader_pose is not None:
            leader[:] = check_pose(leader_pose, "options['leader_pose']", ((3,), (r, 3)))
        if not self._keyed[rows].all():
            self.seed(rows[~self._keyed[rows]], [None] * int((~self._keyed[rows]).sum()))
        episode_keys = np.empty(r, dtype=np.uint64)
        u = np.empty((r, self._draws.size))
        with self._quiet():
            kernel.next_episode(rows, self.stream_keys, self.episodes, self._draws, episode_keys, u)
        if params is not None:
            self.params[rows] = params
        elif self.params.shape[1]:
            self.params[rows] = c.maneuver.params_from_uniforms(u)
        if self._kind < 0:
            self.steps[rows] = 0
            self._python_command(rows)
        with self._quiet():
            kernel.reset(*self._args, rows, episode_keys, relative_state is not None, rel, leader, True)
        self._ready = self._ready or bool((self.episodes >= 0).all())

    def _check_params(self, value, r: int) -> np.ndarray:
        p = self.params.shape[1]
        allowed = f"finite, of shape ({p},) or ({r}, {p}) ({type(self.config.maneuver).__name__}'s " + (
            "parameters)" if p else "parameters: it takes none)")
        arr = as_floats(value, "options['params']", allowed)
        if arr.shape not in ((p,), (r, p)):
            raise ValueError(f"options['params'] must be {allowed}, got shape {arr.shape}: {value!r}")
        return arr

    def _check_relative_state(self, value, r: int) -> np.ndarray:
        c, n = self.config, self.config.n_followers
        rel = as_floats(value, "options['relative_state']", f"finite (x1, x2, x3) or {n} such rows")
        if rel.shape not in ((3,), (n, 3), (r, n, 3)) or not np.all(np.isfinite(rel)):
            raise ValueError(f"options['relative_state'] must be finite (x1, x2, x3) or {n} such rows, "
                             f"got {value!r}")
        rel = np.ascontiguousarray(np.broadcast_to(rel, (r, n, 3)))
        sep = np.hypot(rel[..., 0], rel[..., 1]) / c.zeta
        bad = np.argwhere((sep <= c.r_min) | (sep >= c.r_max))
        if bad.size:
            i = int(bad[0, -1])
            raise ValueError(
                f"options['relative_state'] row {i} has image separation {sep[tuple(bad[0])]:.3f}; "
                f"it must lie strictly between r_min={c.r_min} and r_max={c.r_max}"
            )
        return rel

    def _python_command(self, rows) -> None:
        v, w = self.config.maneuver.velocity(self.steps[rows] * self.config.dt, self.params[rows])
        self.cmd[rows, 0] = v
        self.cmd[rows, 1] = w

    # -------------------------------------------------------------------- step
    def step(self, action: np.ndarray | None = None, horizon: int | None = None) -> None:
        """Advance every env by ``dt``: normalised follower actions ``(B, N, 2)`` (default: the
        ``action`` buffer as it is); ``horizon`` overrides the config's episode length.

        Results are in ``reason``, ``truth`` (see the properties) and ``obs``.  A NaN or inf
        action raises ``ValueError`` and changes nothing.
        """
        if not self._ready:
            never = np.flatnonzero(self.episodes < 0).tolist()
            raise ResetNeeded(f"step() called before reset(): call reset() first (envs never reset: {never})")
        if action is not None:
            self.action[...] = action
        with self._quiet():
            status = self.step_kernel(*self._args, self.action,
                                      self.horizon if horizon is None else int(horizon), self._kind >= 0)
        if status < 0:
            raise NonFiniteActions(f"actions must be finite (no NaN or inf), got {self.action!r}")
        if self._kind < 0:
            self._python_command(slice(None))
            kernel.observe(*self._args)

    @property
    def step_kernel(self):
        """The kernel function :meth:`step` runs: with or without the reality gap's stages, on one
        thread or split over ``VFL_ENV_THREADS`` threads (bit for bit the same results)."""
        if THREADS > 1:
            return kernel.step_gap_threads if self._gap_on else kernel.step_threads
        return kernel.step_gap if self._gap_on else kernel.step

    # ------------------------------------------------------------ read-outs
    def time(self, rows=slice(None)) -> np.ndarray:
        return self.steps[rows] * self.config.dt

    def observe(self) -> np.ndarray:
        """Every follower's observation, ``(B, N, D)`` float32 (see :func:`observation_names`):
        the world's own buffer, overwritten by the next step or reset (copy it to keep it)."""
        return self.obs

    def relative_states(self) -> np.ndarray:
        """Exact relative state of each follower to its parent, ``(B, N, 3)`` (a view)."""
        return self.truth[..., kernel.T_REL:kernel.T_REL + 3]

    relative_state = property(relative_states)

    @property
    def error(self) -> np.ndarray:
        """``(B, N)`` image-plane formation error ``|p - p*|`` (NaN for a follower that had ended)."""
        return self.truth[..., kernel.T_ERROR]

    @property
    def reward(self) -> np.ndarray:
        """``(B, N)`` reward of the last step (0 at reset and for followers that had ended; a view)."""
        return self._reward

    @property
    def applied(self) -> np.ndarray:
        """``(B, N, 2)`` the follower's applied ``(v, w)`` over the last step."""
        return self.truth[..., kernel.T_APPLIED:kernel.T_APPLIED + 2]

    @property
    def actuator(self) -> np.ndarray:
        """``(B, N, 2)`` the actuator state: the (v, w) out of the lag and slew limits over the last
        step, before slip (a view; 0 at reset; only kept with ``actuator_tau`` or ``accel_max``)."""
        return self.gap[..., kernel.G_ACT:kernel.G_ACT + 2]

    @property
    def true_camera(self) -> np.ndarray:
        """``(B, N, 5)`` each follower's true camera of the episode, ``(xi, zeta, delta,
        marker_baseline, focal_px)`` (``marker_baseline``: of its parent's markers); the nominal
        config's values unless ``calibration_error`` > 0 (a view)."""
        return self.gap[..., kernel.G_TRUE:kernel.G_TRUE + 5]

    @property
    def parent_velocity(self) -> np.ndarray:
        """``(B, N, 2)`` the parent's ``(v, w)`` over the last step."""
        return self.truth[..., kernel.T_PVEL:kernel.T_PVEL + 2]

    @property
    def terminated(self) -> np.ndarray:
        """``(B, N)`` bool: ended by the last step (collision, lost sight, parent lost: the codes of
        :data:`~vfl_env.sim.end_reason.TERMINATING`)."""
        return (self.reason > _NONE) & (self.reason < _TIME_LIMIT)

    @property
    def truncated(self) -> np.ndarray:
        """``(B, N)`` bool: reached the episode length in the last step, still alive."""
        return self.reason == _TIME_LIMIT

    def info(self, b: int = 0, i: int = 0) -> dict:
        """The ground truth of env ``b``, follower ``i``, as one env kind's ``info`` dict: numpy views
        of one fresh copy (see :func:`info_arrays` for the keys), ``formation_error`` a float,
        ``visible`` a bool, ``end_reason`` an int (EndReason code)."""
        return self.infos(b, (i,))[0]

    def infos(self, b: int, followers) -> list[dict]:
        """:meth:`info` of each of ``followers`` (indices) of env ``b``, from one copy of the truth."""
        t = self.truth[b].copy()
        error = t[:, kernel.T_ERROR].tolist()
        seen = self.seen[b].tolist()
        reason = self.reason[b].tolist()
        infos = [{"leader_pose": t[i, 0:3], "follower_pose": t[i, 3:6], "leader_velocity": t[i, 6:8],
                  "follower_velocity": t[i, 8:10], "relative_state": t[i, 10:13], "formation_error": error[i],
                  "visible": seen[i], "end_reason": reason[i]} for i in followers]
        if self.calibrated:
            cam = self.true_camera[b].copy()
            for i, info in zip(followers, infos):
                info["true_camera"] = cam[i]
        return infos

    def parent_velocity_now(self) -> np.ndarray:
        """What ``leader_velocity="known"`` reports, ``(B, N, 2)``: the leader's command for the
        coming step, or a follower parent's velocity over the step that just ended."""
        vel = self.velocity.copy()
        vel[:, 0] = self.cmd
        return vel[:, self.parent_index]


def info_arrays(world: World, follower: int | None = None) -> dict[str, np.ndarray]:
    """Ground truth for metrics and tests, ``(B, N, ...)`` per key (never for policies): fresh
    arrays (views of one copy of ``world.truth``); with ``follower``, that follower's ``(B, ...)``
    (only its part of the truth is copied).

    ``leader_pose`` is each follower's *parent* pose (the leader for the single-agent env);
    ``end_reason`` the :class:`~vfl_env.sim.end_reason.EndReason` code.
    """
    at = slice(None) if follower is None else follower
    t = world.truth[:, at].copy()
    out = {
        "leader_pose": t[..., 0:3], "follower_pose": t[..., 3:6], "leader_velocity": t[..., 6:8],
        "follower_velocity": t[..., 8:10], "relative_state": t[..., 10:13], "formation_error": t[..., 13],
        "visible": world.seen[:, at].copy(), "end_reason": world.reason[:, at].copy(),
    }
    if world.calibrated:
        out["true_camera"] = world.true_camera[:, at].copy()
    return out


@contextlib.contextmanager
def _quiet_overflow():
    """Plain-Python kernel: the hash's uint64 arithmetic wraps on purpose."""
    with np.errstate(over="ignore"):
        yield
