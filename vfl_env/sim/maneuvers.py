"""Leader maneuvers: the leader's commanded velocity ``(v, w)`` as a function of time.

A maneuver is evaluated at the start of each step and held over it (zero-order hold), so the
leader's motion is integrated exactly.  Every maneuver is batched: ``velocity(t, params)`` takes
times ``t`` of shape ``(B,)`` and per-episode parameters ``params`` of shape ``(B, n_params)``
(drawn by ``sample(rng)`` at reset; most maneuvers have none).

Names accepted by :func:`make_maneuver` (defaults in the class signatures):

======================  ==========================================================================
``paper``               Sec. V: 1 m/s, turn at 0.3 rad/s on ``[10, 15)`` s, straight again
``straight``            constant speed, no turn
``circle``              constant speed and turn rate (radius ``v / w``)
``weave``               constant speed, sinusoidal turn rate
``figure_eight``        a full circle to the left, then one to the right, repeated
``stop_and_go``         speed varies smoothly (raised cosine) between ``speed`` and ``min_speed``
``random``              smooth random speed and turn rate (sums of sinusoids) from the episode seed,
                        bounded speed, turn rate and acceleration
======================  ==========================================================================

A user may also pass any callable ``t -> (v, w)``; it is called once per env and step.

The built-in maneuvers are also evaluated inside the step kernel (:mod:`vfl_env.sim.kernel`): each
has a numeric ``kernel_kind`` and its constants as ``kernel_constants()``; a callable, or any other
:class:`Maneuver` (a subclass too), is evaluated here in Python and handed to the kernel.
Per-episode parameters come from uniform numbers (``params_from_uniforms``, ``n_draws`` of them
per episode), drawn from the env's counter-based stream at reset.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vfl_env.sim import kernel as _k

__all__ = [
    "Maneuver",
    "Paper",
    "Straight",
    "Circle",
    "Weave",
    "FigureEight",
    "StopAndGo",
    "RandomManeuver",
    "FunctionManeuver",
    "MANEUVERS",
    "make_maneuver",
]


def _positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _finite(name: str, value: float) -> None:
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")


class Maneuver:
    """Base class.  Subclasses set ``nominal_speed`` and implement ``velocity``."""

    #: number of per-episode random parameters ``sample`` draws
    n_params: int = 0
    #: the step kernel's code for this maneuver (-1: evaluated in Python)
    kernel_kind: int = _k.K_PYTHON

    def kernel_constants(self) -> tuple[float, ...]:
        """The constants the step kernel evaluates ``kernel_kind`` with: the fields the kernel names
        for it (``kernel.MANEUVER_FIELDS``, read there by named offsets), in its order."""
        return tuple(float(getattr(self, name)) for name in _k.MANEUVER_FIELDS.get(self.kernel_kind, ()))

    @property
    def n_draws(self) -> int:
        """How many uniforms ``params_from_uniforms`` takes per episode."""
        return 1 if self.n_params else 0

    @property
    def nominal_speed(self) -> float:
        """The leader's nominal forward speed ``s`` (m/s): the controllers' design speed."""
        raise NotImplementedError

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """Per-episode parameters, shape ``(n_params,)``; deterministic maneuvers draw nothing."""
        return np.zeros(0)

    def params_from_uniforms(self, u: np.ndarray) -> np.ndarray:
        """Per-episode parameters ``(R, n_params)`` from uniforms ``u`` ``(R, n_draws)``.

        This base version seeds a generator per row with ``u[:, 0]`` and calls ``sample``, so that
        a subclass needs only ``sample``; a built-in maneuver maps the uniforms directly.
        """
        u = np.asarray(u, dtype=float)
        if not self.n_params:
            return np.zeros((u.shape[0], 0))
        return np.stack([np.asarray(self.sample(np.random.default_rng(int(x * 2**53))), dtype=float)
                         for x in u[:, 0]])

    def velocity(self, t: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded ``(v, w)`` at times ``t`` ``(B,)`` for parameters ``(B, n_params)``."""
        raise NotImplementedError


@dataclass(frozen=True)
class Paper(Maneuver):
    """Sec. V of the paper: constant speed, an unannounced turn on ``[turn_start, turn_end)``."""

    speed: float = 1.0
    turn_rate: float = 0.3
    turn_start: float = 10.0
    turn_end: float = 15.0

    def __post_init__(self) -> None:
        _finite("speed", self.speed)
        _finite("turn_rate", self.turn_rate)
        if not 0 <= self.turn_start <= self.turn_end:
            raise ValueError(
                f"turn_start, turn_end must satisfy 0 <= turn_start <= turn_end, got "
                f"{self.turn_start!r}, {self.turn_end!r}"
            )

    kernel_kind = _k.K_PAPER

    @property
    def nominal_speed(self) -> float:
        return self.speed

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        turning = (t >= self.turn_start) & (t < self.turn_end)
        return np.full(t.shape, self.speed), np.where(turning, self.turn_rate, 0.0)


@dataclass(frozen=True)
class Straight(Maneuver):
    """Constant speed on a straight line."""

    speed: float = 1.0

    def __post_init__(self) -> None:
        _finite("speed", self.speed)

    kernel_kind = _k.K_STRAIGHT

    @property
    def nominal_speed(self) -> float:
        return self.speed

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        return np.full(t.shape, self.speed), np.zeros(t.shape)


@dataclass(frozen=True)
class Circle(Maneuver):
    """Constant speed and turn rate: a circle of radius ``speed / turn_rate``."""

    speed: float = 1.0
    turn_rate: float = 0.3

    def __post_init__(self) -> None:
        _finite("speed", self.speed)
        _finite("turn_rate", self.turn_rate)

    kernel_kind = _k.K_CIRCLE

    @property
    def nominal_speed(self) -> float:
        return self.speed

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        return np.full(t.shape, self.speed), np.full(t.shape, self.turn_rate)


@dataclass(frozen=True)
class Weave(Maneuver):
    """Constant speed, turn rate ``amplitude * sin(2 pi t / period)``."""

    speed: float = 1.0
    amplitude: float = 0.4
    period: float = 10.0

    def __post_init__(self) -> None:
        _finite("speed", self.speed)
        _finite("amplitude", self.amplitude)
        _positive("period", self.period)

    kernel_kind = _k.K_WEAVE

    @property
    def nominal_speed(self) -> float:
        return self.speed

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        return np.full(t.shape, self.speed), self.amplitude * np.sin(2 * np.pi * t / self.period)


@dataclass(frozen=True)
class FigureEight(Maneuver):
    """A full circle of ``radius`` to the left, then one to the right, and so on.

    The turn rate switches sign every ``2 pi radius / speed`` seconds (a step in ``w``).
    """

    speed: float = 1.0
    radius: float = 4.0

    def __post_init__(self) -> None:
        _positive("speed", self.speed)
        _positive("radius", self.radius)

    kernel_kind = _k.K_FIGURE_EIGHT

    @property
    def nominal_speed(self) -> float:
        return self.speed

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        loop = 2 * np.pi * self.radius / self.speed
        sign = np.where(np.floor(t / loop) % 2 == 0, 1.0, -1.0)
        return np.full(t.shape, self.speed), sign * self.speed / self.radius


@dataclass(frozen=True)
class StopAndGo(Maneuver):
    """Straight line, speed ``min_speed + (speed - min_speed) (1 + cos(2 pi t / period)) / 2``.

    It starts at ``speed``, slows smoothly to ``min_speed`` at ``period / 2`` and speeds up again.
    """

    speed: float = 1.0
    min_speed: float = 0.2
    period: float = 15.0

    def __post_init__(self) -> None:
        _finite("speed", self.speed)
        _finite("min_speed", self.min_speed)
        _positive("period", self.period)

    kernel_kind = _k.K_STOP_AND_GO

    @property
    def nominal_speed(self) -> float:
        return self.speed

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)
        mix = 0.5 * (1 + np.cos(2 * np.pi * t / self.period))
        return self.min_speed + (self.speed - self.min_speed) * mix, np.zeros(t.shape)


@dataclass(frozen=True)
class RandomManeuver(Maneuver):
    """Smooth random velocities from the episode seed.

    ``v(t) = v0 + sum_k a_k sin(2 pi f_k t + p_k)`` and ``w(t) = sum_k b_k sin(2 pi g_k t + q_k)``
    with ``n_modes`` modes, ``v0`` uniform in ``speed_range`` shrunk by the modes' amplitude so that
    ``v`` stays inside ``speed_range``, ``|w| <= max_turn_rate`` and frequencies uniform in
    ``(0, max_frequency]`` Hz, so that ``|v'|, |w'|`` are bounded by ``2 pi max_frequency`` times
    the amplitudes.
    """

    speed_range: tuple[float, float] = (0.6, 1.4)
    max_turn_rate: float = 0.5
    max_frequency: float = 0.15
    n_modes: int = 3

    def __post_init__(self) -> None:
        lo, hi = self.speed_range
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise ValueError(f"speed_range must be finite (low, high), got {self.speed_range!r}")
        _positive("max_turn_rate", self.max_turn_rate)
        _positive("max_frequency", self.max_frequency)
        if self.n_modes < 1:
            raise ValueError(f"n_modes must be >= 1, got {self.n_modes!r}")

    @property
    def n_params(self) -> int:  # type: ignore[override]
        return 1 + 6 * self.n_modes

    kernel_kind = _k.K_RANDOM

    @property
    def nominal_speed(self) -> float:
        return 0.5 * (self.speed_range[0] + self.speed_range[1])

    @property
    def n_draws(self) -> int:
        return 6 * self.n_modes + 3

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.params_from_uniforms(rng.uniform(size=(1, self.n_draws)))[0]

    def params_from_uniforms(self, u: np.ndarray) -> np.ndarray:
        """Uniforms in the order: v amplitudes (k), their scale, v0, w amplitudes (k), their scale,
        frequencies (2k: v then w), phases (2k)."""
        u = np.asarray(u, dtype=float)
        lo, hi = self.speed_range
        k = self.n_modes
        amp_v = u[:, :k].copy()
        amp_v *= (0.5 * (hi - lo) / np.maximum(amp_v.sum(-1), 1e-12) * (0.3 + 0.7 * u[:, k]))[:, None]
        total = amp_v.sum(-1)
        v0 = (lo + total) + ((hi - total) - (lo + total)) * u[:, k + 1]
        amp_w = u[:, k + 2 : 2 * k + 2].copy()
        amp_w *= (self.max_turn_rate / np.maximum(amp_w.sum(-1), 1e-12)
                  * (0.3 + 0.7 * u[:, 2 * k + 2]))[:, None]
        freq = self.max_frequency * u[:, 2 * k + 3 : 4 * k + 3]
        phase = 2 * np.pi * u[:, 4 * k + 3 : 6 * k + 3]
        return np.concatenate([v0[:, None], amp_v, freq[:, :k], phase[:, :k], amp_w, freq[:, k:],
                               phase[:, k:]], axis=1)

    def velocity(self, t, params):
        t = np.asarray(t, dtype=float)[..., None]
        p = np.asarray(params, dtype=float)
        k = self.n_modes
        v0 = p[..., 0]
        a, f, ph, b, g, qh = (p[..., 1 + i * k : 1 + (i + 1) * k] for i in range(6))
        v = v0 + np.sum(a * np.sin(2 * np.pi * f * t + ph), axis=-1)
        w = np.sum(b * np.sin(2 * np.pi * g * t + qh), axis=-1)
        return v, w


class FunctionManeuver(Maneuver):
    """Wraps a user callable ``t -> (v, w)`` (``t`` a float in seconds)."""

    def __init__(self, fn: Callable[[float], tuple[float, float]], nominal_speed: float | None = None):
        try:
            v0, w0 = (float(x) for x in fn(0.0))
        except Exception as exc:  # the user's function: report what it did
            raise ValueError(
                f"maneuver callable must map t (float, seconds) -> (v, w); fn(0.0) failed: {exc!r}"
            ) from exc
        if not (math.isfinite(v0) and math.isfinite(w0)):
            raise ValueError(f"maneuver callable returned non-finite (v, w) = ({v0}, {w0}) at t=0")
        self.fn = fn
        self._nominal = v0 if nominal_speed is None else float(nominal_speed)

    @property
    def nominal_speed(self) -> float:
        return self._nominal

    def velocity(self, t, params):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        rows = [[float(x) for x in self.fn(float(ti))] for ti in t.ravel()]
        for ti, row in zip(t.ravel(), rows):
            if len(row) != 2:  # a third value would be dropped silently
                raise ValueError(f"maneuver callable {getattr(self.fn, '__name__', self.fn)!r} must return "
                                 f"(v, w), two numbers; got {len(row)} values at t={ti:g} s")
        out = np.array(rows)
        if not np.all(np.isfinite(out)):
            k = int(np.flatnonzero(~np.isfinite(out).all(axis=1))[0])
            raise ValueError(f"maneuver callable {getattr(self.fn, '__name__', self.fn)!r} returned a "
                             f"non-finite (v, w) = ({out[k, 0]}, {out[k, 1]}) at t={t.ravel()[k]:g} s")
        return out[:, 0].reshape(t.shape), out[:, 1].reshape(t.shape)

    def __repr__(self) -> str:
        return f"FunctionManeuver({getattr(self.fn, '__name__', self.fn)!r})"


MANEUVERS: dict[str, type[Maneuver]] = {
    "paper": Paper,
    "straight": Straight,
    "circle": Circle,
    "weave": Weave,
    "figure_eight": FigureEight,
    "stop_and_go": StopAndGo,
    "random": RandomManeuver,
}


def make_maneuver(spec: str | Maneuver | Callable) -> Maneuver:
    """A maneuver from a name in :data:`MANEUVERS`, a :class:`Maneuver`, or a callable."""
    if isinstance(spec, Maneuver):
        return spec
    if isinstance(spec, str):
        if spec not in MANEUVERS:
            raise ValueError(f"maneuver must be one of {sorted(MANEUVERS)} or a callable, got {spec!r}")
        return MANEUVERS[spec]()
    if callable(spec):
        return FunctionManeuver(spec)
    raise ValueError(
        f"maneuver must be a name in {sorted(MANEUVERS)}, a Maneuver or a callable t -> (v, w), "
        f"got {spec!r}"
    )
