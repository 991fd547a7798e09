"""What both baselines share: the env's parameters, the observation layout, batching, actions.

Nothing here is a control formula: it reads a :class:`~vfl_env.sim.config.WorldConfig` (from any
env kind, or from explicit numbers), finds the named entries of an observation with
:func:`~vfl_env.sim.world.observation_names`, and converts physical ``(v, w)`` to the env's
normalised action with :func:`~vfl_env.sim.actions.velocity_to_action` (which saturates at the
actuator limits, exactly as the env does).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from vfl_env.sim.config import LEADER_VELOCITY_MODES, SENSING_MODES, WorldConfig, make_config
from vfl_env.sim.world import observation_names

__all__ = ["EnvParameters", "config_of", "ObservationLayout", "Batch", "DEFAULTS", "Actuator", "GapModel",
           "check_latency", "check_pair"]

#: the env defaults, which the baselines' explicit-parameter constructors default to as well
DEFAULTS = WorldConfig()


@dataclass(frozen=True)
class EnvParameters:
    """The env parameters a baseline needs (units as in :class:`~vfl_env.sim.config.WorldConfig`).

    ``s`` is the design speed: the leader's nominal forward speed (m/s), from
    ``config.maneuver.nominal_speed``.  ``slots`` are the image-plane slots ``(N, 2)`` of the
    config; the policies read each follower's slot from its observation instead, so one instance
    serves followers with different slots.
    """

    delta: float = DEFAULTS.delta
    zeta: float = DEFAULTS.zeta
    r_min: float = DEFAULTS.r_min
    r_max: float = DEFAULTS.r_max
    v_max: float = DEFAULTS.v_max
    w_max: float = DEFAULTS.w_max
    dt: float = DEFAULTS.dt
    s: float = DEFAULTS.maneuver.nominal_speed
    sensing: str = "pose"
    leader_velocity: str = DEFAULTS.leader_velocity
    slots: tuple[tuple[float, float], ...] = tuple(map(tuple, DEFAULTS.slots.tolist()))

    def __post_init__(self) -> None:
        for name in ("delta", "zeta", "r_min", "r_max", "v_max", "w_max", "dt", "s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("zeta", "r_min", "r_max", "v_max", "w_max", "dt"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.r_min >= self.r_max:
            raise ValueError(f"need r_min < r_max, got r_min = {self.r_min!r}, r_max = {self.r_max!r}")
        if self.sensing not in SENSING_MODES:
            raise ValueError(f"sensing must be one of {SENSING_MODES}, got {self.sensing!r}")
        if self.leader_velocity not in LEADER_VELOCITY_MODES:
            raise ValueError(
                f"leader_velocity must be one of {LEADER_VELOCITY_MODES}, got {self.leader_velocity!r}"
            )
        slots = np.asarray(self.slots, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "slots", tuple(tuple(map(float, row)) for row in slots))

    @classmethod
    def from_config(cls, config: WorldConfig) -> EnvParameters:
        return cls(
            delta=config.delta, zeta=config.zeta, r_min=config.r_min, r_max=config.r_max,
            v_max=config.v_max, w_max=config.w_max, dt=config.dt,
            s=float(config.maneuver.nominal_speed), sensing=config.sensing,
            leader_velocity=config.leader_velocity, slots=tuple(map(tuple, config.slots)),
        )

    @classmethod
    def from_env(cls, env: Any) -> EnvParameters:
        return cls.from_config(config_of(env))


def config_of(env: Any) -> WorldConfig:
    """The :class:`WorldConfig` behind ``env``.

    Accepts a ``WorldConfig`` itself, the Gymnasium env (bare or wrapped: ``gym.make``, ``Monitor``),
    the project's vector envs, the PettingZoo ParallelEnv or AEC env (through ``unwrapped``), a
    Gymnasium ``SyncVectorEnv`` / ``AsyncVectorEnv`` of vfl_env envs (wrapped or not) and a
    Stable-Baselines3 ``VecEnv`` (both through ``get_attr``: the first sub-env's config).  Raises
    ``ValueError`` otherwise.
    """
    if isinstance(env, WorldConfig):
        return env
    base = getattr(env, "unwrapped", env)
    config = getattr(base, "config", None)
    if isinstance(config, WorldConfig):
        return config
    get_attr = getattr(base, "get_attr", None)
    if callable(get_attr):
        # Gymnasium's vector envs (they have single_observation_space) take the name only and answer
        # for every sub-env; SB3's VecEnvs take indices too
        gymnasium_vector = hasattr(base, "single_observation_space")
        try:
            config = get_attr("config")[0] if gymnasium_vector else get_attr("config", [0])[0]
        except (AttributeError, IndexError):
            config = None
        if isinstance(config, WorldConfig):
            return config
    raise ValueError(
        f"env = {env!r} is not a vfl_env environment: expected env.unwrapped.config (or an SB3 "
        "VecEnv over one) to be a vfl_env.sim.WorldConfig"
    )


class ObservationLayout:
    """Where each named entry sits in one follower's observation (see ``observation_names``)."""

    def __init__(self, sensing: str, leader_velocity: str):
        self.names = observation_names(make_config(sensing=sensing, leader_velocity=leader_velocity))
        self.size = len(self.names)
        self._index = {name: i for i, name in enumerate(self.names)}

    def has(self, name: str) -> bool:
        return name in self._index

    def take(self, obs: np.ndarray, *names: str) -> np.ndarray:
        """The entries ``names`` of a ``(B, D)`` observation as a float64 ``(B, len(names))``."""
        return np.asarray(obs[:, [self._index[n] for n in names]], dtype=float)


class Batch:
    """An observation given to ``predict`` as ``(D,)``, ``(B, D)`` or a ``{agent: (D,)}`` dict,
    seen as ``(B, D)``, and the way back to the caller's form."""

    def __init__(self, observation: Any, size: int):
        self.keys: list | None = None
        if isinstance(observation, Mapping):
            self.keys = list(observation)
            obs = np.stack([np.asarray(observation[k], dtype=float) for k in self.keys]) if self.keys \
                else np.zeros((0, size))
        else:
            obs = np.asarray(observation, dtype=float)
        self.single = obs.ndim == 1
        obs = obs[None] if self.single else obs
        if obs.ndim != 2 or obs.shape[-1] != size:
            raise ValueError(
                f"observation must have shape ({size},) or (B, {size}) for this env's observation "
                f"layout, got shape {np.shape(observation)}"
            )
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation must be finite (no NaN or inf), got {observation!r}")
        self.obs = obs
        self.n = obs.shape[0]

    def state_rows(self, state: Any, width: int) -> tuple[np.ndarray, np.ndarray]:
        """``state`` as ``(B, width)`` floats, and a ``(B,)`` mask of rows that have none yet.

        ``None`` (or, for a dict observation, an agent missing from the state dict) means no state.
        """
        arr = np.zeros((self.n, width))
        fresh = np.ones(self.n, dtype=bool)
        if state is None:
            return arr, fresh
        if self.keys is not None:
            if not isinstance(state, Mapping):
                raise ValueError(f"state must be a dict keyed like the observation dict, got {state!r}")
            for i, k in enumerate(self.keys):
                if state.get(k) is not None:
                    arr[i] = self._row(state[k], width, f"state[{k!r}]")
                    fresh[i] = False
            return arr, fresh
        value = np.asarray(state, dtype=float)
        if value.size != self.n * width:
            raise ValueError(
                f"state must have shape ({self.n}, {width}) (as returned by predict for this "
                f"observation), got shape {value.shape}"
            )
        return value.reshape(self.n, width), np.zeros(self.n, dtype=bool)

    def start_rows(self, episode_start: Any) -> np.ndarray:
        """``episode_start`` as a ``(B,)`` bool mask (``None``: no row starts)."""
        if episode_start is None:
            return np.zeros(self.n, dtype=bool)
        if self.keys is not None and isinstance(episode_start, Mapping):
            return np.array([bool(episode_start.get(k, False)) for k in self.keys], dtype=bool)
        value = np.asarray(episode_start, dtype=bool)
        if value.size == 1:
            return np.full(self.n, bool(value.ravel()[0]))
        if value.size != self.n:
            raise ValueError(f"episode_start must have {self.n} entries, got shape {value.shape}")
        return value.reshape(self.n)

    @staticmethod
    def _row(value: Any, width: int, name: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.size != width:
            raise ValueError(f"{name} must have {width} entries, got shape {arr.shape}")
        return arr.reshape(width)

    def out(self, rows: np.ndarray) -> Any:
        """``(B, ...)`` back to the caller's form."""
        if self.keys is not None:
            return {k: rows[i] for i, k in enumerate(self.keys)}
        return rows[0] if self.single else rows


# ------------------------------------------------------------------------------ the reality gap
def check_latency(value: Any, name: str = "latency_steps") -> int:
    """``value`` as an ``int >= 0`` (steps), or ``ValueError`` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0 (steps), got {value!r}")
    return int(value)


def check_pair(value: Any, name: str, unit: str) -> tuple[float, float]:
    """One number ``>= 0`` (both channels) or two ``(v, w)`` as a float pair, or ``ValueError``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(3, np.nan)
    if isinstance(value, (bool, np.bool_)):
        arr = np.full(3, np.nan)
    if arr.ndim == 0:
        arr = np.array([arr, arr])
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError(f"{name} must be one finite number >= 0 or two (v, w) ({unit}), got {value!r}")
    return float(arr[0]), float(arr[1])


class Actuator:
    """The follower's actuator as the env models it (its nominal ``actuator_tau`` and ``accel_max``).

    From the command ``u`` (after the env's clipping) and the velocity ``a`` applied the step before,
    the velocity applied this step is ``a' = e^(-dt/tau) a + (1 - e^(-dt/tau)) u`` (the first-order
    lag, exact over ``dt``; ``a' = u`` where ``tau = 0``), then limited to ``|a' - a| <= a_max dt``
    (where ``a_max > 0``).  The env's actuator is at rest (``a = 0``) when an episode starts.
    """

    def __init__(self, dt: float, tau: tuple[float, float] = (0.0, 0.0),
                 accel_max: tuple[float, float] = (0.0, 0.0)):
        self.dt = float(dt)
        self.tau = check_pair(tau, "actuator_tau", "s")
        self.accel_max = check_pair(accel_max, "accel_max", "m/s^2, rad/s^2")
        self.lagged = np.array([t > 0.0 for t in self.tau])
        self.lag = np.array([math.exp(-self.dt / t) if t > 0.0 else 0.0 for t in self.tau])
        self.gain = np.array([-math.expm1(-self.dt / t) if t > 0.0 else 1.0 for t in self.tau])
        self.limited = np.array([a > 0.0 for a in self.accel_max])
        self.limit = np.array([a * self.dt if a > 0.0 else np.inf for a in self.accel_max])
        #: whether the applied velocity is the command (no lag, no slew limit)
        self.identity = not (self.lagged.any() or self.limited.any())

    def apply(self, applied: np.ndarray, command: np.ndarray) -> np.ndarray:
        """The velocity applied this step, ``(B, 2)``, from last step's ``applied`` and ``command``."""
        out = np.where(self.lagged, self.lag * applied + self.gain * command, command)
        if self.limited.any():
            out = np.clip(out, applied - self.limit, applied + self.limit)
        return out

    def __repr__(self) -> str:
        return f"Actuator(dt={self.dt}, tau={self.tau}, accel_max={self.accel_max})"


class GapModel:
    """What a compensating baseline is told about the reality gap: the nominal ``latency_steps`` and
    the :class:`Actuator` (the values of the env config's ``latency_steps``, ``actuator_tau`` and
    ``accel_max``; all 0 for the nominal model, where a policy behaves exactly as without one)."""

    def __init__(self, dt: float, latency_steps: int = 0, actuator_tau: Any = (0.0, 0.0),
                 accel_max: Any = (0.0, 0.0)):
        self.latency_steps = check_latency(latency_steps)
        self.actuator = Actuator(dt, actuator_tau, accel_max)
        #: whether there is anything to compensate
        self.active = self.latency_steps > 0 or not self.actuator.identity

    @staticmethod
    def options_from(config: WorldConfig) -> dict[str, Any]:
        """The gap keywords of ``config`` (0 for a config that predates them)."""
        return {"latency_steps": getattr(config, "latency_steps", 0),
                "actuator_tau": getattr(config, "actuator_tau", (0.0, 0.0)),
                "accel_max": getattr(config, "accel_max", (0.0, 0.0))}
