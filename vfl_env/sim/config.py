"""The one frozen configuration of a follow-the-leader world, validated once at construction.

Units: lengths in metres, angles in radians, time in seconds.  ``desired``, ``r_min`` and
``r_max`` are in the unwarped image plane (ground coordinates divided by the camera height
``zeta``; with the default ``zeta = 1`` image-plane units are metres).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vfl_env.sim.formation import default_slots, resolve_parents, topological_order
from vfl_env.sim.maneuvers import Maneuver, make_maneuver
from vfl_env.sim.validate import check_agents, check_steps

__all__ = ["WorldConfig", "make_config", "with_episode_limit", "SENSING_MODES", "LEADER_VELOCITY_MODES",
           "CONFIG_KEYWORDS", "GAP_KEYWORDS", "MAX_LATENCY", "MAX_DT", "MAX_NOISE_STD"]

SENSING_MODES = ("pose", "position", "panoramic")
LEADER_VELOCITY_MODES = ("hidden", "known")
RENDER_MODES = ("rgb_array", "human")
MAX_LATENCY = 1000
#: the longest control period (s): past it the leader moves up to v * dt between two frames and the
#: follower loses sight within a step (the paper's camera runs at 30 Hz; 1 Hz is far below any camera)
MAX_DT = 1.0
#: the largest pixel noise std (px): five times the image's half-width at the default focal_px (200),
#: past it a measurement holds no information about the leader
MAX_NOISE_STD = 1000.0
"""Bound on ``latency_steps + latency_jitter`` (each follower keeps that many frames + 1)."""


@dataclass(frozen=True)
class WorldConfig:
    """Every parameter of a follow-the-leader world (single, vector and multi-agent envs alike)."""

    maneuver: str | Maneuver | Callable = "paper"
    """Leader maneuver: a name (see :mod:`vfl_env.sim.maneuvers`), a Maneuver or ``t -> (v, w)``.
    Stored resolved, as a :class:`Maneuver`."""
    n_followers: int = 1
    """Number of followers N (1 for the single-agent env)."""
    formation: str | tuple[int, ...] = "chain"
    """``"chain"``, ``"wedge"`` or a parent list (``-1`` = the leader); see ``parents``."""
    desired: tuple[float, float] | tuple[tuple[float, float], ...] | None = None
    """Desired image-plane slot (x1*, x2*) of the parent in each follower's frame: one pair for all,
    N pairs, or None for the formation's default (1.5, 1.0) echelon / V.  See ``slots``."""
    sensing: str = "pose"
    """``pose``: (p1, p2, phi); ``position``: (p1, p2); ``panoramic``: raw image of both markers."""
    leader_velocity: str = "hidden"
    """``known`` appends the parent's (v, w) to the observation (a communication channel)."""
    xi: float = 1.0
    """Central panoramic camera parameter in [0, 1] (0 perspective, 1 parabolic mirror)."""
    zeta: float = 1.0
    """Camera height above the ground (m), > 0."""
    delta: float = 0.2
    """Camera offset ahead of the follower's axle (m); the feedback-linearising controller needs != 0."""
    marker_baseline: float = 0.3
    """Distance (m) of the leader's second marker ahead of its axle, > 0."""
    focal_px: float = 200.0
    """Pixels per unit of calibrated raw image coordinate (sets the scale of ``noise_std``), > 0."""
    noise_std: float = 0.0
    """Std of Gaussian noise (pixels) added to each marker in the raw panoramic image, in
    [0, ``MAX_NOISE_STD`` = 1000]."""
    dropout: float = 0.0
    """Probability in [0, 1) that a marker is not seen in a step (its last measurement is held)."""
    dt: float = 0.05
    """Control period (s) over which all velocities are held, in (0, ``MAX_DT`` = 1]."""
    max_steps: int | None = None
    """Episode length in steps before truncation; None means 30 s of simulated time."""
    r_min: float = 0.5
    """Collision separation (image plane): an episode terminates when |p| < r_min."""
    r_max: float = 4.0
    """Loss-of-sight separation (image plane): an episode terminates when |p| > r_max."""
    v_max: float = 2.0
    """Follower speed limit (m/s): action a_v = 1 commands v_max."""
    w_max: float = 2.0
    """Follower turn-rate limit (rad/s): action a_w = 1 commands w_max."""
    start_spread: tuple[float, float, float] = (0.4, 0.4, 0.3)
    """Half-widths of the uniform random start around the desired slot: (x1, x2, x3)."""
    error_scale: float = 0.25
    """Reward scale: reward = exp(-error / error_scale) - effort_weight * |a|^2."""
    effort_weight: float = 0.01
    """Weight of the control-effort term (normalised action) in the reward, >= 0."""
    latency_steps: int = 0
    """Reality gap: the camera part of the observation at step k is the frame taken at step k - L
    (integer L >= 0; the first L steps see the reset frame).  0: none."""
    latency_jitter: int = 0
    """Reality gap: each frame arrives 0..J extra steps late (uniform, drawn per frame and follower);
    a follower observes the newest frame that has arrived, so its age is L..L+J.  0: none."""
    actuator_tau: float | tuple[float, float] = (0.0, 0.0)
    """Reality gap: first-order lag time constants (tau_v, tau_w) >= 0 (s) from the command to the
    applied (v, w), exact over dt; one number sets both.  0: the command is applied at once."""
    accel_max: float | tuple[float, float] = (0.0, 0.0)
    """Reality gap: slew limits (a_v, a_w) >= 0 (m/s^2, rad/s^2) on the applied (v, w), after the lag;
    one number sets both.  0: none."""
    slip_std: float | tuple[float, float] = (0.0, 0.0)
    """Reality gap: multiplicative process noise (sigma_v, sigma_w) >= 0: a follower moves with
    v (1 + n_v), w (1 + n_w), n ~ N(0, sigma^2) per step; one number sets both.  0: none."""
    calibration_error: float = 0.0
    """Reality gap: relative half-width e in [0, 1) of the per-episode true camera and marker
    geometry (xi, zeta, focal_px, delta, marker_baseline) around this nominal config.  0: none."""
    render_mode: str | None = None
    """``None``, ``"rgb_array"`` or ``"human"``."""
    _parents: tuple[int, ...] = field(init=False, repr=False, compare=False)
    _order: tuple[int, ...] = field(init=False, repr=False, compare=False)
    _slots: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """(Over ~60 lines: one check per field, each naming the field, its value and what is allowed,
        before any work.)"""
        check_agents(self.n_followers)  # before the formation's tuples are built
        def number(name: str, lo: float = -math.inf, hi: float = math.inf, lo_open=False,
                   hi_open=False, allowed: str = "") -> None:
            value = getattr(self, name)
            ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
                value, bool) and math.isfinite(value)
            if ok:
                ok = (value > lo if lo_open else value >= lo) and (value < hi if hi_open else value <= hi)
            if not ok:
                raise ValueError(f"{name} must be {allowed}, got {value!r}")

        number("xi", 0.0, 1.0, allowed="a number in [0, 1]")
        number("zeta", 0.0, lo_open=True, allowed="a finite number > 0")
        number("delta", allowed="a finite number (metres)")
        number("marker_baseline", 0.0, lo_open=True, allowed="a finite number > 0")
        number("focal_px", 0.0, lo_open=True, allowed="a finite number > 0")
        number("noise_std", 0.0, allowed="a finite number >= 0 (pixels)")
        number("dropout", 0.0, 1.0, hi_open=True, allowed="a probability in [0, 1)")
        number("dt", 0.0, lo_open=True, allowed="a finite number > 0 (seconds)")
        if self.dt > MAX_DT:
            raise ValueError(f"dt must be at most MAX_DT = {MAX_DT:g} s (a control period; past it the "
                             f"leader moves out of sight between two frames), got {self.dt!r}")
        if self.noise_std > MAX_NOISE_STD:
            raise ValueError(f"noise_std must be at most MAX_NOISE_STD = {MAX_NOISE_STD:g} px (past it a "
                             f"measurement holds nothing of the leader), got {self.noise_std!r}")
        number("r_min", 0.0, lo_open=True, allowed="a finite number > 0")
        number("r_max", 0.0, lo_open=True, allowed="a finite number > 0")
        if self.r_min >= self.r_max:
            raise ValueError(f"r_min must be < r_max, got r_min={self.r_min!r}, r_max={self.r_max!r}")
        number("v_max", 0.0, lo_open=True, allowed="a finite number > 0 (m/s)")
        number("w_max", 0.0, lo_open=True, allowed="a finite number > 0 (rad/s)")
        number("error_scale", 0.0, lo_open=True, allowed="a finite number > 0")
        number("effort_weight", 0.0, allowed="a finite number >= 0")
        for name in ("latency_steps", "latency_jitter"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0 (steps), got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.latency_steps + self.latency_jitter > MAX_LATENCY:
            raise ValueError(f"latency_steps + latency_jitter must be <= {MAX_LATENCY} steps (the ring "
                             f"buffer holds that many frames per follower), got latency_steps="
                             f"{self.latency_steps!r}, latency_jitter={self.latency_jitter!r}")
        for name, unit in (("actuator_tau", "s"), ("accel_max", "m/s^2, rad/s^2"), ("slip_std", "")):
            object.__setattr__(self, name, _pair(name, getattr(self, name), unit))
        number("calibration_error", 0.0, 1.0, hi_open=True,
               allowed="a relative half-width in [0, 1) (0.1 = +-10 %)")
        if self.max_steps is not None and (
            isinstance(self.max_steps, bool) or not isinstance(self.max_steps, (int, np.integer))
            or self.max_steps < 1
        ):
            raise ValueError(f"max_steps must be None or an integer >= 1, got {self.max_steps!r}")
        if self.sensing not in SENSING_MODES:
            raise ValueError(f"sensing must be one of {SENSING_MODES}, got {self.sensing!r}")
        if self.leader_velocity not in LEADER_VELOCITY_MODES:
            raise ValueError(
                f"leader_velocity must be one of {LEADER_VELOCITY_MODES}, got {self.leader_velocity!r}"
            )
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {self.render_mode!r}")
        spread = _floats("start_spread", self.start_spread)
        if spread.shape != (3,) or not np.all(np.isfinite(spread)) or np.any(spread < 0):
            raise ValueError(f"start_spread must be three finite numbers >= 0, got {self.start_spread!r}")
        object.__setattr__(self, "start_spread", tuple(map(float, spread)))
        object.__setattr__(self, "maneuver", make_maneuver(self.maneuver))
        object.__setattr__(self, "_parents", resolve_parents(self.formation, self.n_followers))
        if not isinstance(self.formation, str):
            object.__setattr__(self, "formation", self._parents)
        object.__setattr__(self, "_order", topological_order(self._parents))
        if self.desired is not None:
            d = _floats("desired", self.desired)
            n = self.n_followers
            if d.shape not in ((2,), (n, 2)) or not np.all(np.isfinite(d)):
                raise ValueError(
                    f"desired must be one (x1*, x2*) pair or {n} pairs of finite numbers, "
                    f"got {self.desired!r}"
                )
            object.__setattr__(self, "desired", tuple(map(float, d)) if d.ndim == 1
                               else tuple(tuple(map(float, row)) for row in d))
        if self.desired is None:
            slots = default_slots(self._parents, r_min=self.r_min, r_max=self.r_max)
        else:
            slots = np.broadcast_to(np.asarray(self.desired, dtype=float), (self.n_followers, 2)).copy()
        slots.setflags(write=False)
        object.__setattr__(self, "_slots", slots)
        sep = np.linalg.norm(self.slots, axis=-1)
        bad = np.flatnonzero((sep <= self.r_min) | (sep >= self.r_max))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"desired slot {tuple(float(v) for v in self.slots[i])} of follower {i} has separation "
                f"{sep[i]:.3f}, "
                f"which must lie strictly between r_min={self.r_min} and r_max={self.r_max}"
            )

    @property
    def parents(self) -> tuple[int, ...]:
        """Parent of each follower (-1 = the leader)."""
        return self._parents

    @property
    def order(self) -> tuple[int, ...]:
        """Followers with every parent before its children (computed once)."""
        return self._order

    @property
    def slots(self) -> np.ndarray:
        """Desired image-plane slot of each follower, ``(N, 2)`` (computed once; a fresh copy)."""
        return self._slots.copy()

    @property
    def horizon(self) -> int:
        """Episode length in steps: ``max_steps``, or 30 s of simulated time."""
        return self.max_steps if self.max_steps is not None else max(1, round(30.0 / self.dt))

    def replace(self, **changes) -> WorldConfig:
        """A copy with some fields changed (validated again)."""
        return make_config(**{**self.as_kwargs(), **changes})

    def as_kwargs(self) -> dict:
        """The init fields as a dict."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}


def _pair(name: str, value, unit: str) -> tuple[float, float]:
    """A (v, w) pair of finite numbers >= 0, or one such number for both, as a tuple of floats."""
    allowed = (f"a pair (v, w) of finite numbers >= 0{' (' + unit + ')' if unit else ''} or one such "
               "number for both")
    try:
        arr = np.asarray(value)
        ok = arr.dtype.kind in "iuf" and arr.shape in ((), (2,))
    except (TypeError, ValueError):
        ok = False
    if ok:
        arr = arr.astype(float)
        ok = bool(np.all(np.isfinite(arr)) and np.all(arr >= 0))
    if not ok:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return (float(arr), float(arr)) if arr.ndim == 0 else (float(arr[0]), float(arr[1]))


def _floats(name: str, value) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numbers, got {value!r}") from exc


#: the keywords :func:`make_config` (and every env) takes
CONFIG_KEYWORDS = tuple(f.name for f in dataclasses.fields(WorldConfig) if f.init)
#: the reality-gap keywords (each off by default: latency, actuator dynamics, slip, miscalibration)
GAP_KEYWORDS = ("latency_steps", "latency_jitter", "actuator_tau", "accel_max", "slip_std",
                "calibration_error")


def make_config(**kwargs) -> WorldConfig:
    """Build a :class:`WorldConfig`; an unknown keyword raises ``TypeError`` listing the known ones.

    The message starts in Python's own wording ("... got an unexpected keyword argument 'x'"), which
    clients match on: TorchRL's ``GymEnv`` passes ``frameskip`` and retries without it on that text.
    """
    unknown = [k for k in kwargs if k not in CONFIG_KEYWORDS]
    if unknown:
        others = f" (and {', '.join(map(repr, unknown[1:]))})" if len(unknown) > 1 else ""
        raise TypeError(f"WorldConfig.__init__() got an unexpected keyword argument {unknown[0]!r}{others}; "
                        f"known: {', '.join(CONFIG_KEYWORDS)}")
    return WorldConfig(**kwargs)


def with_episode_limit(config: dict, **limits: int | None) -> dict:
    """The config keywords ``config`` with ``max_steps`` set from a client's episode limit.

    ``limits`` are the clients' names for the episode length: ``max_episode_steps`` (Gymnasium's
    ``gym.make`` / ``make_vec``), ``max_cycles`` (PettingZoo).  Each given one (not None) must be
    an integer >= 1, and all given ones, ``max_steps`` included, must agree: the config's
    ``horizon`` is then the one episode length of every creation path.  ``config`` is not changed.

    >>> with_episode_limit({"dt": 0.1}, max_episode_steps=1000)
    {'dt': 0.1, 'max_steps': 1000}
    >>> with_episode_limit({"max_steps": 300}, max_cycles=400)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: max_steps=300 and max_cycles=400 disagree: both set the episode length in steps; ...
    """
    given = {"max_steps": config.get("max_steps")} if config.get("max_steps") is not None else {}
    for name, value in limits.items():
        value = check_steps(value, name)
        if value is None:
            continue
        for other, known in given.items():
            if known != value:
                raise ValueError(f"{other}={known} and {name}={value} disagree: both set the episode "
                                 "length in steps; give one of them")
        given[name] = int(value)
    if not given:
        return dict(config)
    return {**config, "max_steps": next(iter(given.values()))}
