"""Controller 2 of the paper (Sec. IV-B): linear state feedback on a Luenberger observer.

Every formula is in :mod:`vfl_env.sim.linearization`; this module only wires them to the env (the
observer's per-step prediction is :func:`~vfl_env.sim.linearization.augmented_rk4`, the unchecked
step behind :func:`~vfl_env.sim.linearization.augmented_step`, on inputs checked once per call).

(Over ~400 lines: one controller: its design, observer, regulator and latency/lag compensation share
one state layout.)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from baselines.common import (
    DEFAULTS,
    Batch,
    EnvParameters,
    GapModel,
    ObservationLayout,
    check_latency,
    check_pair,
    config_of,
)
from vfl_env.sim.actions import action_to_velocity, velocity_to_action
from vfl_env.sim.kinematics import wrap_angle
from vfl_env.sim.linearization import (
    LEADER_MODELS,
    augmented_rk4,
    discrete_observer_gain,
    discrete_state_feedback_gain,
    equilibrium,
    is_observable,
    linearize,
    loop_radius,
    regulator_equations,
    sampled_closed_loop,
    steady_formation,
    zoh_discretize,
)

__all__ = ["ObserverLinearPolicy", "LinearDesign", "STATE_SIZE", "DEFAULT_POLES", "DEFAULT_OBSERVER_POLES",
           "DEFAULT_Q", "DEFAULT_R", "DEFAULT_W", "DEFAULT_V", "LEADER_MODELS",
           "lag_coefficients", "lagged_state_feedback_gain"]

#: LQR weights (diagonals) of the regulated block (x1, x2, x3) and the input (v, w), Bryson's rule
DEFAULT_Q = (1.0 / 0.1**2, 1.0 / 0.1**2, 1.0 / 0.3**2)
DEFAULT_R = (1.0 / 1.0**2, 1.0 / 1.0**2)
#: Kalman observer intensities (diagonals): process W on (x1, x2, x3, v_l, w_l), measurement V on
#: (x1, x2[, x3 = phi]); per-sample covariances are W dt and V / dt
DEFAULT_W = (1e-3, 1e-3, 1e-3, 0.25, 0.25)
DEFAULT_V = (1e-4, 1e-4, 1e-2)
#: the alternative (method="place"): continuous-time poles (1/s) of the block (x1, x2, x3)
DEFAULT_POLES = (-1.0, -1.5, -2.0)
#: and of the observer (observer_method="place"), each at most rank C times
DEFAULT_OBSERVER_POLES = (-3.0, -3.5, -4.0, -4.5, -5.0)
#: the observer state per follower: (x1^, x2^, x3^, v_l^, w_l^) and the (v, w) applied last step
#: (without latency compensation; ``ObserverLinearPolicy.state_size`` in general)
STATE_SIZE = 7

_ENV_FIELDS = ("delta", "zeta", "r_min", "r_max", "v_max", "w_max", "dt", "s", "sensing",
               "leader_velocity", "slots")
_OBSERVER_MODELS = ("nonlinear", "linear")
#: the leader-velocity feed-forward: exact steady formation, regulator equations, or none
FEEDFORWARD_MODES = ("exact", "linear", "none")


def _weights(value, size: int, name: str) -> np.ndarray:
    """A weight matrix from a diagonal (``size`` numbers) or a ``(size, size)`` matrix, checked."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and arr.size == size:
        arr = np.diag(arr)
    if arr.shape != (size, size) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {size} diagonal entries or a {size}x{size} matrix, got {value!r}")
    if np.any(np.linalg.eigvalsh(0.5 * (arr + arr.T)) < 0):
        raise ValueError(f"{name} = {value!r} must be positive semi-definite")
    return arr


@dataclass(frozen=True)
class LinearDesign:
    """The design at one slot: linearisation, sampled gains and the sampled closed loop."""

    x_star: np.ndarray  #: slot (x1*, x2*) in metres
    s: float  #: the design speed (m/s)
    xa_star: np.ndarray  #: equilibrium (x1*, x2*, 0, s, 0)
    u_star: np.ndarray  #: (s, 0)
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray  #: (2, 5), or (3, 5) when phi is used
    K: np.ndarray  #: (2, 5): u~[k] = -K x~^[k]
    L: np.ndarray  #: (5, 2 or 3): x^[k] = x^-[k] + L (y[k] - C x^-[k])
    Ad: np.ndarray
    Bd: np.ndarray
    #: (2, 2): the gain on the actuator state's deviation ``a~[k-1]`` of a design with an actuator
    #: lag, ``u~[k] = -K x~^[k] - Km a~[k-1]`` (zero columns for a channel without lag); None without
    Km: np.ndarray | None = None
    #: the regulated block's sampled loop ``Aa - Ba Ka`` of a design with an actuator lag (plant and
    #: lag states), None without
    regulated: np.ndarray | None = None

    def closed_loop(self, dt: float) -> np.ndarray:
        """The linear sampled-data loop (plant, hold, gain, observer), ``(10, 10)``, without the
        reality gap (:meth:`ObserverLinearPolicy.sampled_loop` has it)."""
        return sampled_closed_loop(self.A, self.B, self.C, self.K, self.L, dt)

    def radius(self, dt: float) -> float:
        """Spectral radius of the loop's own modes (regulated block and observer error), see
        :func:`~vfl_env.sim.linearization.loop_radius`: < 1 for a stable loop.  With an actuator
        lag the regulated block is the one of the lag-augmented model (:attr:`regulated`)."""
        if self.regulated is None:
            return loop_radius(self.A, self.B, self.C, self.K, self.L, dt)
        observer = np.linalg.eigvals(self.Ad - self.L @ self.C @ self.Ad)
        return float(np.max(np.abs(np.r_[np.linalg.eigvals(self.regulated), observer])))


#: the design arrays ``predict`` gathers per row
_GATHERED = ("xa_star", "u_star", "K", "L", "Ad", "Bd")


def _hashable(matrix: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(row) for row in np.asarray(matrix, dtype=float).tolist())


@dataclass(frozen=True)
class _DesignSpec:
    """Everything a design depends on besides the slot (hashable: the key of :func:`_design`)."""

    s: float
    delta: float
    dt: float
    leader_model: str
    use_phi: bool
    method: str
    poles: tuple[float, ...]
    Q: tuple[tuple[float, ...], ...]
    R: tuple[tuple[float, ...], ...]
    observer_method: str
    observer_poles: tuple[float, ...]
    W: tuple[tuple[float, ...], ...]
    V: tuple[tuple[float, ...], ...]
    feedforward: str
    actuator_tau: tuple[float, float] = (0.0, 0.0)


@functools.lru_cache(maxsize=4096)
def _design(key: tuple[float, float], spec: _DesignSpec) -> LinearDesign:
    """The design at the slot ``key`` (metres, rounded to 9 decimals), computed once per process for
    each distinct ``(slot, spec)`` and shared, read-only, by every policy with that spec."""
    x_star = np.array(key)
    A, B, C = linearize(x_star, spec.s, spec.delta, spec.leader_model, measure_phi=spec.use_phi)
    if not is_observable(A, C):
        raise ValueError(f"the linearisation at slot {key}, s = {spec.s} is not observable")
    Km = regulated = None
    if any(t > 0.0 for t in spec.actuator_tau):
        K, Km, regulated = lagged_state_feedback_gain(
            A, B, spec.dt, spec.actuator_tau, np.array(spec.Q), np.array(spec.R),
            feedforward=spec.feedforward == "linear")
    else:
        K = discrete_state_feedback_gain(A, B, spec.dt, spec.method, poles=spec.poles, Q=np.array(spec.Q),
                                         R=np.array(spec.R), feedforward=spec.feedforward == "linear")
    L = discrete_observer_gain(A, C, spec.dt, spec.observer_method, poles=spec.observer_poles,
                               W=np.array(spec.W), V=np.array(spec.V))
    xa_star, u_star = equilibrium(x_star, spec.s, spec.delta)
    Ad, Bd = zoh_discretize(A, B, spec.dt)
    d = LinearDesign(x_star=x_star, s=spec.s, xa_star=xa_star, u_star=u_star, A=A, B=B, C=C, K=K, L=L,
                     Ad=Ad, Bd=Bd, Km=Km, regulated=regulated)
    radius = d.radius(spec.dt)
    if not radius < 1.0:
        raise ValueError(
            f"the sampled loop at slot {key}, dt = {spec.dt} is unstable (spectral "
            f"radius {radius:.4f}); choose slower poles or a smaller dt"
        )
    for arr in (x_star, xa_star, u_star, A, B, C, K, L, Ad, Bd, Km, regulated):
        if arr is not None:
            arr.setflags(write=False)
    return d


def lag_coefficients(dt: float, tau: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """``(e^(-dt/tau), 1 - e^(-dt/tau))`` per channel ``(v, w)``; ``(0, 1)`` where ``tau = 0``."""
    lag = np.array([math.exp(-dt / t) if t > 0.0 else 0.0 for t in tau])
    gain = np.array([-math.expm1(-dt / t) if t > 0.0 else 1.0 for t in tau])
    return lag, gain


def lagged_state_feedback_gain(
    A: np.ndarray, B: np.ndarray, dt: float, tau: tuple[float, float], Q: np.ndarray, R: np.ndarray,
    feedforward: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sampled LQR of the regulated block with the actuator lag in the design model.

    The env applies ``a[k] = Lam a[k-1] + (I - Lam) u[k]`` (``Lam = diag(e^(-dt/tau))``) and moves
    with ``a[k]`` for ``dt``; on the exact zero-order-hold block ``(Ad_c, Bd_c)`` of ``(x1, x2, x3)``
    the augmented state ``z[k] = (x_c[k], a_l[k-1])`` (``a_l``: the channels with ``tau > 0``) obeys::

        z[k+1] = [[Ad_c, Bd_c,l Lam_l], [0, Lam_l]] z[k] + [[Bd_c (I - Lam)], [(I - Lam)_l]] u[k]

    and ``[K_x, K_a]`` is its discrete LQR with ``Q dt`` on ``x_c``, nothing on ``a``, ``R dt`` on
    ``u`` (as :func:`~vfl_env.sim.linearization.discrete_state_feedback_gain` without lag).  With
    ``feedforward`` the leader columns solve the regulator equations for the augmented law: at rest
    ``x~_c = Pi w``, ``a~ = u~ = Gamma w``, so ``K_12 = -(K_x Pi + Km Gamma + Gamma)``.  Returns
    ``K = [K_x, K_12]`` ``(2, 5)``, ``Km`` ``(2, 2)`` (zero columns where ``tau = 0``) and the
    regulated loop ``Aa - Ba Ka``.  Needs some ``tau > 0``.
    """
    lagged = [i for i in range(2) if tau[i] > 0.0]
    if not lagged:
        raise ValueError(f"actuator_tau = {tau!r}: a lagged design needs some tau > 0")
    lag, gain = lag_coefficients(dt, tau)
    Ad_c, Bd_c = zoh_discretize(A[:3, :3], B[:3], dt)
    n = 3 + len(lagged)
    Aa = np.zeros((n, n))
    Aa[:3, :3] = Ad_c
    Aa[:3, 3:] = Bd_c[:, lagged] * lag[lagged]
    Aa[3:, 3:] = np.diag(lag[lagged])
    Ba = np.zeros((n, 2))
    Ba[:3] = Bd_c * gain
    for j, i in enumerate(lagged):
        Ba[3 + j, i] = gain[i]
    Qa = np.zeros((n, n))
    Qa[:3, :3] = Q * dt
    P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, R * dt)
    Ka = np.linalg.solve(R * dt + Ba.T @ P @ Ba, Ba.T @ P @ Aa)
    K_x = Ka[:, :3]
    Km = np.zeros((2, 2))
    Km[:, lagged] = Ka[:, 3:]
    if feedforward:
        Pi, Gamma = regulator_equations(A, B)
        K_12 = -(K_x @ Pi + Km @ Gamma + Gamma)
    else:
        K_12 = np.zeros((2, A.shape[0] - 3))
    return np.hstack([K_x, K_12]), Km, Aa - Ba @ Ka


class ObserverLinearPolicy:
    """The observer-based linear controller of Sec. IV-B as an SB3-style policy.

    **Model.**  The corrected eq. 19 augmented with the leader's velocities, ``xa = (x1, x2, x3, v_l,
    w_l)``, linearised about the slot ``x* = (zeta p1*, zeta p2*)`` and the design speed ``s`` for the
    env's ``delta`` (:func:`~vfl_env.sim.linearization.linearize`; any ``delta``, including 0).  The
    leader model is a choice (``leader_model``):

    - ``"random_walk"`` (default): ``v_l, w_l`` constant plus process noise, i.e. integrators in the
      observer.  A steady turn or a speed different from ``s`` is then estimated without bias;
    - ``"decaying"``: the paper's eq. 26 with ``a = 0`` (``v_l -> s``, ``w_l -> 0`` at rate 1), which
      biases the estimate in a steady turn: in a 0.3 rad/s circle at ``dt = 0.05`` the estimate settles
      at ``w_l^ = 0.18`` rad/s with the default gains (0.008 m of steady error; 0.12 rad/s and 0.15 m
      with the paper's fixed poles and linear feed-forward), where the random walk gives 0.300 and no
      error (``docs/baselines.md``).

    The measurement is ``y = (x1, x2) = zeta (p1, p2)``, plus ``x3 = phi`` when the env measures it
    (``sensing="pose"``) and ``use_phi`` is true (the default then); a reported leader velocity is
    ignored.  The policy works with ``sensing="position"`` and ``"pose"``.

    **Design (discrete time).**  The env holds every action for ``dt``, so both gains are designed on
    the exact zero-order-hold model at the env's ``dt``.  By default ``K_c`` is the sampled LQR
    (:func:`~vfl_env.sim.linearization.discrete_state_feedback_gain`, ``method="lqr"``) with the
    Bryson weights :data:`DEFAULT_Q`, :data:`DEFAULT_R` (errors of 0.1 m, 0.1 m, 0.3 rad against 1 m/s
    and 1 rad/s of input), and ``L`` the steady-state Kalman gain
    (:func:`~vfl_env.sim.linearization.discrete_observer_gain`, ``observer_method="lqe"``) with
    :data:`DEFAULT_W`, :data:`DEFAULT_V`.  The leader states are an exogenous block (uncontrollable;
    at eigenvalue 1 for the random walk): ``K_c`` acts on ``(x1, x2, x3)`` and ``K_12`` is the
    regulator-equation feed-forward of the estimated leader velocities, so a correctly estimated
    constant turn leaves no image-plane error.  Fixed poles are the alternative (``method="place"``,
    ``poles`` in 1/s, mapped to ``exp(poles dt)``; ``observer_method="place"``): they do not scale with
    the leader speed, because the lateral offset ``x2 - (x1* + delta) x3`` can only be corrected
    through the heading at a rate ``s``; fixed poles then need gains like ``1 / s`` (observer gains
    like ``1 / s^2``), which at ``s = 0.3`` m/s saturate the turn rate and amplify pixel noise into
    loss of sight.  The numbers behind the defaults are in ``docs/baselines.md``.  The loop is checked at
    construction: the regulated and observer modes (:meth:`LinearDesign.radius`) inside the unit
    circle, the block ``(x1, x2, x3)`` controllable and ``(A, C)`` observable; ``s = 0`` raises
    ``ValueError`` naming ``s`` (with ``s = 0`` the leader must move for the design to exist).

    **Observer.**  A predictor-corrector (current) observer: each step predicts the estimate over
    ``dt`` with the input actually applied (after saturation), then corrects it with the new
    measurement through ``L``.  By default (``observer_model="nonlinear"``) the prediction integrates
    the nonlinear augmented model (:func:`~vfl_env.sim.linearization.augmented_step`): near the slot
    its error dynamics are the designed linear ones, and away from it the prediction stays right where
    the linear model would drift.  ``observer_model="linear"`` predicts with ``(Ad, Bd)`` instead.

    **State.**  ``predict`` returns the estimate as ``state``, an array ``(B, 7)`` (or ``(7,)``
    for one observation, or a dict per agent): ``(x1^, x2^, x3^, v_l^, w_l^)`` in metres, rad,
    m/s, rad/s, and the ``(v, w)`` applied.  Pass it back with the next observation.
    ``state=None``, and rows with ``episode_start`` true, start from the current measurement with
    ``x3^ = phi`` (or 0 without it), ``v_l^ = s``, ``w_l^ = 0``.  Gains are designed per slot (read
    from the observation) and cached, so one instance serves followers with different slots: a
    design is computed once per process for each distinct slot and design parameters (dt, speed,
    leader model, weights or poles) and shared by every policy built with them, and ``predict`` is
    one numpy pass over all rows, whatever their slots.
    Weights are given as diagonals (or full matrices); ``V`` has 3 entries, the last for ``phi``
    (only its first 2 are used without ``phi``).

    **Reality gap** (``docs/baselines.md``).  ``latency_steps`` ``L``, ``actuator_tau`` and
    ``accel_max`` are the delay and actuator the design compensates (all 0 by default: the nominal
    controller, bit for bit; ``from_env(env, compensate=True)`` takes the env config's values).
    With ``L > 0`` the observer corrects its estimate of the frame's step (``L`` steps ago, or the
    reset frame in an episode's first ``L`` steps) and predicts it forward to the current step with
    the velocities applied since; ``state`` rows then hold ``(x^ (5), a (2), x^ of the frame (5), a of
    the L steps before (2 L), steps predicted ahead)``, ``13 + 2 L`` entries (:attr:`state_size`).  With
    an actuator lag the LQR is designed on the lag-augmented exact sampled model
    (:func:`lagged_state_feedback_gain`) and the law feeds back the modelled applied velocity ``a``
    (the :class:`~baselines.common.Actuator`: lag, then slew limit, from rest at an episode start),
    which is also the observer's input.  :meth:`sampled_loop` is the linear loop on any delay and lag.
    """

    def __init__(
        self,
        *,
        method: str = "lqr",
        poles: tuple[float, ...] | np.ndarray = DEFAULT_POLES,
        Q: Any = DEFAULT_Q,
        R: Any = DEFAULT_R,
        observer_method: str = "lqe",
        observer_poles: tuple[float, ...] | np.ndarray = DEFAULT_OBSERVER_POLES,
        W: Any = DEFAULT_W,
        V: Any = DEFAULT_V,
        leader_model: str = "random_walk",
        use_phi: bool | None = None,
        observer_model: str = "nonlinear",
        feedforward: str = "exact",
        delta: float = DEFAULTS.delta,
        zeta: float = DEFAULTS.zeta,
        r_min: float = DEFAULTS.r_min,
        r_max: float = DEFAULTS.r_max,
        v_max: float = DEFAULTS.v_max,
        w_max: float = DEFAULTS.w_max,
        dt: float = DEFAULTS.dt,
        s: float = DEFAULTS.maneuver.nominal_speed,
        sensing: str = "position",
        leader_velocity: str = DEFAULTS.leader_velocity,
        slots: tuple[tuple[float, float], ...] | np.ndarray = EnvParameters.slots,
        latency_steps: int = 0,
        actuator_tau: float | tuple[float, float] = (0.0, 0.0),
        accel_max: float | tuple[float, float] = (0.0, 0.0),
    ):
        """(Over ~60 lines: one check per keyword, then the design of every configured slot, so that
        a bad setting fails here and not at the first step.)"""
        self.params = EnvParameters(delta=delta, zeta=zeta, r_min=r_min, r_max=r_max, v_max=v_max,
                                    w_max=w_max, dt=dt, s=s, sensing=sensing,
                                    leader_velocity=leader_velocity, slots=slots)
        p = self.params
        self.gap = GapModel(p.dt, latency_steps, actuator_tau, accel_max)
        if method == "place" and self.gap.actuator.lagged.any():
            raise ValueError(
                f"actuator_tau = {self.gap.actuator.tau!r} with method = 'place': the lag-augmented "
                "design is an LQR (method='lqr'); fixed poles are only offered without an actuator lag")
        if p.s == 0.0:
            raise ValueError(
                f"s = {p.s!r}: the linear observer design needs a moving leader (nominal speed "
                "s != 0); at s = 0 the linearisation is neither stabilisable nor observable "
                "(Sec. IV-B, Brockett)"
            )
        if p.sensing not in ("pose", "position"):
            raise ValueError(
                f"sensing = {p.sensing!r}: the observer needs the leader's image position (p1, p2); "
                "use sensing='position' or 'pose'"
            )
        if observer_model not in _OBSERVER_MODELS:
            raise ValueError(f"observer_model must be one of {_OBSERVER_MODELS}, got {observer_model!r}")
        if leader_model not in LEADER_MODELS:
            raise ValueError(f"leader_model must be one of {LEADER_MODELS}, got {leader_model!r}")
        if method not in ("lqr", "place"):
            raise ValueError(f"method must be 'lqr' or 'place', got {method!r}")
        if observer_method not in ("lqe", "place"):
            raise ValueError(f"observer_method must be 'lqe' or 'place', got {observer_method!r}")
        if use_phi is None:
            use_phi = p.sensing == "pose"
        if use_phi and p.sensing != "pose":
            raise ValueError(
                f"use_phi = True needs sensing='pose' (phi measured), got sensing = {p.sensing!r}")
        self.use_phi = bool(use_phi)
        n_out = 3 if self.use_phi else 2
        V = np.asarray(V, dtype=float)
        if V.ndim == 1 and V.size == 3 and n_out == 2:
            V = V[:2]
        self.method, self.poles = method, tuple(np.ravel(poles).tolist())
        self.Q, self.R = _weights(Q, 3, "Q"), _weights(R, 2, "R")
        self.observer_method, self.observer_poles = observer_method, tuple(np.ravel(observer_poles).tolist())
        self.W, self.V = _weights(W, 5, "W"), _weights(V, n_out, "V")
        self.leader_model = leader_model
        self.observer_model = observer_model
        if feedforward not in FEEDFORWARD_MODES:
            raise ValueError(f"feedforward must be one of {FEEDFORWARD_MODES}, got {feedforward!r}")
        self.feedforward = feedforward
        self.layout = ObservationLayout(p.sensing, p.leader_velocity)
        self._spec = _DesignSpec(
            s=p.s, delta=p.delta, dt=p.dt, leader_model=leader_model, use_phi=self.use_phi,
            method=method, poles=self.poles, Q=_hashable(self.Q), R=_hashable(self.R),
            observer_method=observer_method, observer_poles=self.observer_poles, W=_hashable(self.W),
            V=_hashable(self.V), feedforward=feedforward, actuator_tau=self.gap.actuator.tau)
        L_d = self.gap.latency_steps
        #: the width of one row of ``state``: 7 without latency, ``13 + 2 L`` with ``L`` steps
        self.state_size = STATE_SIZE + (6 + 2 * L_d if L_d else 0)
        self._designs: dict[tuple[float, float], LinearDesign] = {}
        self._rows: tuple[np.ndarray, dict[str, np.ndarray]] | None = None
        for slot in p.slots:  # design (and check) every configured slot now
            self.design(np.asarray(slot) * p.zeta)

    @classmethod
    def from_env(cls, env: Any, compensate: bool = False, **options: Any) -> ObserverLinearPolicy:
        """Build from ``env``'s config (Gymnasium env or wrapper, vector env, PettingZoo env, SB3
        VecEnv, or a ``WorldConfig``); ``options`` are constructor keywords and override the
        env-derived ones (``s`` is ``config.maneuver.nominal_speed``, ``slots`` ``config.slots``).

        ``compensate=True`` tells the design the config's nominal ``latency_steps``, ``actuator_tau``
        and ``accel_max`` (0 for a config without them); by default the controller is the nominal
        design, whatever the env does."""
        if not isinstance(compensate, (bool, np.bool_)):
            raise ValueError(f"compensate must be True or False, got {compensate!r}")
        config = config_of(env)
        params = EnvParameters.from_config(config)
        derived = {k: getattr(params, k) for k in _ENV_FIELDS}
        if compensate:
            derived.update(GapModel.options_from(config))
        return cls(**{**derived, **options})

    def design(self, x_star: np.ndarray) -> LinearDesign:
        """The (cached) design at the slot ``x_star = (x1*, x2*)`` in metres."""
        key = (round(float(x_star[0]), 9), round(float(x_star[1]), 9))
        found = self._designs.get(key)
        if found is None:
            found = self._designs[key] = _design(key, self._spec)
        return found

    def _gains(self, p_star: np.ndarray) -> dict[str, np.ndarray]:
        """Per-row stacks ``(B, ...)`` of the design arrays for image-plane slots ``p_star (B, 2)``.

        One design per distinct slot (usually one for all rows), gathered per row; the gathered
        stacks are kept and reused while the rows' slots stay the same (the usual case: a slot
        changes only when an episode starts), so a step costs one comparison.
        """
        last = self._rows
        if last is not None and last[0].shape == p_star.shape and np.array_equal(last[0], p_star):
            return last[1]
        x_star = self.params.zeta * p_star
        slots, row_of = np.unique(np.round(x_star, 9), axis=0, return_inverse=True)
        designs = [self.design(slot) for slot in slots]
        gains = {}
        for name in _GATHERED + (("Km",) if designs[0].Km is not None else ()):
            arr = np.stack([getattr(d, name) for d in designs])[row_of.ravel()]
            arr.setflags(write=False)
            gains[name] = arr
        self._rows = (p_star.copy(), gains)
        return gains

    def sampled_loop(self, x_star: np.ndarray, latency_steps: int | None = None,
                     actuator_tau: float | tuple[float, float] | None = None) -> np.ndarray:
        """The linear sampled-data loop of this controller at the slot ``x_star`` (metres) on the
        linearised plant whose measurement is ``latency_steps`` old and whose applied velocity
        follows the command through the lag ``actuator_tau`` (defaults: the ones the policy
        compensates, so the loop it was designed for); stable iff every eigenvalue is inside the
        unit circle.

        The leader moves at the design speed (its deviation is 0; the observer's estimate of it is
        part of the loop), the law is linearised (the exact feed-forward's linearisation is the
        regulator-equation one), nothing saturates and a slew limit is left out.  State, in
        deviations: the plant ``(x~_c (3), a~ (2), x~_c of the last L steps (3 L))``, then the
        controller's, as in ``state``: ``(x^ (5), u (2))`` for the nominal controller, ``(x^ (5),
        a (2)[, x^ of the frame (5), a of the L steps before (2 L)])`` for a compensating one (its
        own copies of the applied velocities, in steady state: ``L`` steps predicted ahead).
        """
        d = self.design(np.asarray(x_star, dtype=float))
        lat_p = self.gap.latency_steps if latency_steps is None else check_latency(latency_steps)
        tau_p = (self.gap.actuator.tau if actuator_tau is None
                 else check_pair(actuator_tau, "actuator_tau", "s"))
        lag_p, gain_p = lag_coefficients(self.params.dt, tau_p)
        lag_c, gain_c = lag_coefficients(self.params.dt, self.gap.actuator.tau)
        lat_c, comp = self.gap.latency_steps, self.gap.active
        Km = np.zeros((2, 2)) if d.Km is None else d.Km
        K_x = d.K[:, :3]
        if self.feedforward == "none":
            K_loop = d.K
        else:
            Pi, Gamma = regulator_equations(d.A, d.B)
            K_loop = np.hstack([K_x, -(K_x @ Pi + Km @ Gamma + Gamma)])
        Ad, Bd, C, L = d.Ad, d.Bd, d.C, d.L
        n_plant = 5 + 3 * lat_p
        n_ctrl = 7 + ((5 + 2 * lat_c) if comp and lat_c else 0)
        S = np.eye(n_plant + n_ctrl)
        n = S.shape[0]
        xc, ap = S[:, :3], S[:, 3:5]
        buf = S[:, 5:n_plant].reshape(n, lat_p, 3)
        y = (buf[:, -1] if lat_p else xc) @ C[:, :3].T
        c = S[:, n_plant:]
        if not comp:
            pred = c[:, :5] @ Ad.T + c[:, 5:7] @ Bd.T
            est = pred + (y - pred @ C.T) @ L.T
            u = -est @ K_loop.T
            ctrl = [est, u]
        else:
            m = c[:, 5:7]
            if lat_c:
                history = np.concatenate([c[:, 12:].reshape(n, lat_c, 2), m[:, None]], axis=1)
                pred = c[:, 7:12] @ Ad.T + history[:, 0] @ Bd.T
            else:
                history = m[:, None]
                pred = c[:, :5] @ Ad.T + m @ Bd.T
            est = pred + (y - pred @ C.T) @ L.T
            x = est
            for t in range(1, lat_c + 1):
                x = x @ Ad.T + history[:, t] @ Bd.T
            u = -x @ K_loop.T - m @ Km.T
            m_new = lag_c * m + gain_c * u
            ctrl = [x, m_new] + ([est, history[:, 1:].reshape(n, 2 * lat_c)] if lat_c else [])
        ap_new = lag_p * ap + gain_p * u
        xc_new = xc @ Ad[:3, :3].T + ap_new @ Bd[:3].T
        plant = [xc_new, ap_new] + ([xc[:, None], buf[:, :-1]] if lat_p else [])
        plant = [plant[0], plant[1]] + ([np.concatenate(plant[2:], axis=1).reshape(n, 3 * lat_p)]
                                        if lat_p else [])
        return np.concatenate(plant + ctrl, axis=1).T

    def measurement(self, obs: np.ndarray) -> np.ndarray:
        """``y`` ``(B, 2)`` or ``(B, 3)``: ``zeta (p1, p2)`` and, with ``use_phi``, ``phi``."""
        y = self.params.zeta * self.layout.take(obs, "p1", "p2")
        if self.use_phi:
            y = np.concatenate([y, self.layout.take(obs, "phi")], axis=-1)
        return y

    def initial_estimate(self, y: np.ndarray) -> np.ndarray:
        """The estimate ``(x1, x2, phi or 0, s, 0)`` from measurements ``y`` ``(B, 2 or 3)``."""
        xa = np.zeros(y.shape[:-1] + (5,))
        xa[..., : y.shape[-1]] = y
        xa[..., 3] = self.params.s
        return xa

    def step(self, obs: np.ndarray, state: np.ndarray, fresh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One observer update and control for ``(B, D)`` observations and ``(B, 7)`` states, of the
        nominal controller (no latency or actuator model; :meth:`predict` serves both).

        Returns physical ``(v, w)`` ``(B, 2)`` (before saturation) and the updated estimates
        ``(B, 5)``.  Rows in ``fresh`` start from :meth:`initial_estimate`.
        """
        if self.gap.active:
            raise ValueError("step() is the nominal controller's; this policy compensates latency_steps = "
                             f"{self.gap.latency_steps}, {self.gap.actuator!r}: use predict()")
        if obs.shape[0] == 0:
            return np.zeros((0, 2)), np.zeros((0, 5))
        y = self.measurement(obs)
        g = self._gains(self.layout.take(obs, "p1_star", "p2_star"))
        xa, u_prev = state[:, :5].copy(), state[:, 5:7]
        est = self._correct(self._predict(xa, u_prev, g), y, g)
        if fresh.any():
            est = np.where(fresh[:, None], self.initial_estimate(y), est)
        est[:, 2] = wrap_angle(est[:, 2])
        return self._law(est, g), est

    def _predict(self, xa: np.ndarray, u: np.ndarray, g: dict[str, np.ndarray]) -> np.ndarray:
        """The observer's model over one step: ``xa (B, 5)`` after holding ``u (B, 2)`` for ``dt``."""
        p = self.params
        if self.observer_model == "nonlinear":
            # one RK4 step per control period: local error < 1e-5 at dt 0.1, |w| 2 rad/s
            return augmented_rk4(xa, u, p.s, p.delta, p.dt, self.leader_model)
        dev = xa - g["xa_star"]
        return g["xa_star"] + np.einsum("bij,bj->bi", g["Ad"], dev) + np.einsum(
            "bij,bj->bi", g["Bd"], u - g["u_star"])

    def _correct(self, pred: np.ndarray, y: np.ndarray, g: dict[str, np.ndarray]) -> np.ndarray:
        """The measurement update ``x^ = x^- + L (y - C x^-)`` (the heading innovation wrapped)."""
        innovation = y - pred[:, : y.shape[-1]]
        if self.use_phi:
            innovation[:, 2] = wrap_angle(innovation[:, 2])
        return pred + np.einsum("bij,bj->bi", g["L"], innovation)

    def _law(self, est: np.ndarray, g: dict[str, np.ndarray],
             applied: np.ndarray | None = None) -> np.ndarray:
        """``(v, w)`` for estimates ``est (B, 5)``; with an actuator lag in the design, also from the
        velocity ``applied (B, 2)`` the actuator holds (its deviation from the feed-forward)."""
        p = self.params
        dev = est - g["xa_star"]
        if self.feedforward == "exact":  # aim at the steady formation for the estimated (v_l, w_l)
            x3_ss, u_ss = steady_formation(g["xa_star"][:, :2], est[:, 3], est[:, 4], p.delta)
            dev[:, 2] = wrap_angle(est[:, 2] - x3_ss)
            u = u_ss - np.einsum("bij,bj->bi", g["K"][:, :, :3], dev[:, :3])
            target = u_ss
        else:
            dev[:, 2] = wrap_angle(dev[:, 2])
            u = g["u_star"] - np.einsum("bij,bj->bi", g["K"], dev)
            target = g["u_star"]
        if applied is not None and "Km" in g:
            u = u - np.einsum("bij,bj->bi", g["Km"], applied - target)
        return u

    def _gap_step(self, obs: np.ndarray, rows: np.ndarray,
                  fresh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` of a compensating policy: normalised actions ``(B, 2)`` and states.

        The observer runs on the measurement's own time axis: at step ``k`` the frame is of step
        ``j = max(k - L, 0)``; its estimate ``x^[j]`` is predicted with the velocity applied at
        ``j - 1`` and corrected with the frame (only when a new frame arrives: not in the first ``L``
        steps, which see the reset frame), then predicted forward over the ``c = min(k, L)`` steps
        to ``k`` with the velocities applied since (a Smith-predictor-like prediction).  The law acts
        on that current estimate and, with an actuator lag, on the modelled actuator state; the
        applied velocities come from the nominal :class:`~baselines.common.Actuator`.
        """
        p = self.params
        n, lat = obs.shape[0], self.gap.latency_steps
        y = self.measurement(obs)
        g = self._gains(self.layout.take(obs, "p1_star", "p2_star"))
        applied = np.where(fresh[:, None], 0.0, rows[:, 5:7])  # the actuator rests at a reset
        if lat:
            frame = rows[:, 7:12]
            older = rows[:, 12 : 12 + 2 * lat].reshape(n, lat, 2)
            history = np.concatenate([older, applied[:, None]], axis=1)
            history[fresh] = 0.0
            ahead = np.where(fresh, 0, np.minimum(rows[:, -1] + 1, lat))
            new_frame = rows[:, -1] >= lat
            est = self._correct(self._predict(frame, history[:, 0], g), y, g)
            est = np.where(new_frame[:, None], est, frame)
        else:
            est = self._correct(self._predict(rows[:, :5], applied, g), y, g)
        est = np.where(fresh[:, None], self.initial_estimate(y), est)
        est[:, 2] = wrap_angle(est[:, 2])
        current = est
        if lat:
            for i in range(lat):  # rows predict over their last `ahead` steps
                moving = i >= lat - ahead
                if moving.any():
                    current = np.where(moving[:, None], self._predict(current, history[:, i + 1], g), current)
            current = current.copy()
            current[:, 2] = wrap_angle(current[:, 2])
        u = self._law(current, g, applied)
        action = velocity_to_action(u, p.v_max, p.w_max)
        now = self.gap.actuator.apply(applied, action_to_velocity(action, p.v_max, p.w_max))
        parts = [current, now]
        if lat:
            parts += [est, history[:, 1:].reshape(n, 2 * lat), ahead[:, None].astype(float)]
        return action, np.concatenate(parts, axis=-1)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        """SB3's interface: observation ``(D,)``, ``(B, D)`` or ``{agent: (D,)}`` -> normalised
        actions (float32) and the new ``state`` (``(state_size,)``, ``(B, state_size)`` or a dict),
        see the class docstring."""
        batch = Batch(observation, self.layout.size)
        rows, fresh = batch.state_rows(state, self.state_size)
        fresh = fresh | batch.start_rows(episode_start)
        if self.gap.active:
            if batch.n == 0:
                return batch.out(np.zeros((0, 2), np.float32)), batch.out(np.zeros((0, self.state_size)))
            action, new = self._gap_step(batch.obs, rows, fresh)
            return batch.out(action), batch.out(new)
        u, est = self.step(batch.obs, rows, fresh)
        p = self.params
        action = velocity_to_action(u, p.v_max, p.w_max)
        applied = action_to_velocity(action, p.v_max, p.w_max)
        return batch.out(action), batch.out(np.concatenate([est, applied], axis=-1))

    def __repr__(self) -> str:
        return (f"ObserverLinearPolicy(method={self.method!r}, observer_method={self.observer_method!r}, "
                f"leader_model={self.leader_model!r}, use_phi={self.use_phi}, delta={self.params.delta}, "
                f"s={self.params.s}, dt={self.params.dt}"
                + (f", latency_steps={self.gap.latency_steps}, actuator_tau={self.gap.actuator.tau}, "
                   f"accel_max={self.gap.actuator.accel_max}" if self.gap.active else "") + ")")
