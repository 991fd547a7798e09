"""Controller 2 of the paper (Sec. IV-B): linear state feedback on a Luenberger observer.

Every formula is in :mod:`vfl_env.sim.linearization`; this module only wires them to the env.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.common import DEFAULTS, Batch, EnvParameters, ObservationLayout
from vfl_env.sim.actions import action_to_velocity, velocity_to_action
from vfl_env.sim.kinematics import wrap_angle
from vfl_env.sim.linearization import (
    augmented_step,
    discrete_observer_gain,
    discrete_state_feedback_gain,
    equilibrium,
    is_observable,
    is_stabilizable,
    linearize,
    sampled_closed_loop,
    zoh_discretize,
)

__all__ = ["ObserverLinearPolicy", "LinearDesign", "STATE_SIZE", "DEFAULT_POLES", "DEFAULT_OBSERVER_POLES"]

#: continuous-time closed-loop poles (1/s) of the controllable block (x1, x2, x3)
DEFAULT_POLES = (-1.0, -1.5, -2.0)
#: continuous-time observer poles (1/s): faster than the loop, each at most twice (rank C = 2)
DEFAULT_OBSERVER_POLES = (-3.0, -3.5, -4.0, -4.5, -5.0)
#: the observer state per follower: (x1^, x2^, x3^, v_l^, w_l^) and the (v, w) applied last step
STATE_SIZE = 7

_ENV_FIELDS = ("delta", "zeta", "r_min", "r_max", "v_max", "w_max", "dt", "s", "sensing",
               "leader_velocity", "slots")
_OBSERVER_MODELS = ("nonlinear", "linear")


@dataclass(frozen=True)
class LinearDesign:
    """The design at one slot: linearisation, sampled gains and the sampled closed loop."""

    x_star: np.ndarray  #: slot (x1*, x2*) in metres
    xa_star: np.ndarray  #: equilibrium (x1*, x2*, 0, s, 0)
    u_star: np.ndarray  #: (s, 0)
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray  #: (2, 5): u~[k] = -K x~^[k]
    L: np.ndarray  #: (5, 2): x^[k] = x^-[k] + L (y[k] - C x^-[k])
    Ad: np.ndarray
    Bd: np.ndarray

    def closed_loop(self, dt: float) -> np.ndarray:
        """The linear sampled-data loop (plant, hold, gain, observer), ``(10, 10)``."""
        return sampled_closed_loop(self.A, self.B, self.C, self.K, self.L, dt)


class ObserverLinearPolicy:
    """The observer-based linear controller of Sec. IV-B as an SB3-style policy.

    **Model.**  The corrected eq. 19 augmented with the leader's velocities (eqs. 26-27, ``a = 0``),
    ``xa = (x1, x2, x3, v_l, w_l)``, linearised about the slot ``x* = (zeta p1*, zeta p2*)`` and the
    design speed ``s`` for the env's ``delta`` (:func:`~vfl_env.sim.linearization.linearize`; any
    ``delta``, including 0).  Only ``y = (x1, x2) = zeta (p1, p2)`` is used: ``phi`` (with
    ``sensing="pose"``) and a reported leader velocity are ignored, so the policy works with
    ``sensing="position"`` and ``"pose"``.

    **Discrete time.**  The env holds every action for ``dt``, so the design is done on the
    zero-order-hold model at the env's ``dt``
    (:func:`~vfl_env.sim.linearization.discrete_state_feedback_gain`,
    :func:`~vfl_env.sim.linearization.discrete_observer_gain`): the continuous-time ``poles``
    (1/s) are mapped to ``exp(poles dt)``, so the sampled loop has the designed modes at any ``dt``
    (no emulation error; the loop is checked at construction: every eigenvalue of
    :func:`~vfl_env.sim.linearization.sampled_closed_loop` inside the unit circle).  The state
    feedback carries the leader-velocity feed-forward ``K_12`` (regulator equations), so that a
    correctly estimated constant turn would leave no image-plane error.  The estimate is not
    correct in a steady turn, though: the leader model of eq. 26 lets turns die out, so in a
    0.3 rad/s circle (dt = 0.01) the observer settles at w_l^ = 0.12 rad/s and a steady error of 0.155 m
    (``docs/reproduce/claims/lfs.md``).

    **Observer.**  A predictor-corrector (current) Luenberger observer: each step predicts the
    estimate over ``dt`` with the input actually applied (after saturation), then corrects it with
    the new measurement through the linear gain ``L`` (``eig(Ad - L C Ad) = exp(observer_poles
    dt)``).  By default (``observer_model="nonlinear"``) the prediction integrates the nonlinear
    augmented model (:func:`~vfl_env.sim.linearization.augmented_step`), i.e.
    ``x^' = f~(x^, u) + L (y - C x^)`` discretised per step: near the slot its error dynamics are
    the designed linear ones, and away from it (a large heading error, the ``x2 w_f`` coupling
    during a turn) the prediction stays right where the linear model would drift.
    ``observer_model="linear"`` predicts with ``(Ad, Bd)`` instead (the textbook linear observer).

    **Defaults.**  ``poles = (-1, -1.5, -2)``, observer poles ``(-3, -3.5, ..., -5)`` 1/s.  In the
    Sec. V run (``dt`` 0.01 or 0.05) these never saturate the actuators and give an RMS error within a
    few percent of the best set tried; faster loop poles react harder to the still-wrong early estimates
    and saturate, and faster observer poles (``-5 ... -9``) halve the turn peak but triple the error
    under 1 px of image noise.  ``method="lqr"`` (``Q``, ``R``) and ``observer_method="lqe"``
    (``W``, ``V``) are the alternatives (with the identity defaults they are slower).  The design
    needs ``s != 0`` (with ``s = 0`` the model is neither stabilisable nor observable: the leader
    must move); construction raises ``ValueError`` naming ``s`` otherwise, and checks
    stabilisability and observability.

    **State.**  ``predict`` returns the estimate as ``state``, an array ``(B, 7)`` (or ``(7,)``
    for one observation, or a dict per agent): ``(x1^, x2^, x3^, v_l^, w_l^)`` in metres, rad,
    m/s, rad/s, and the ``(v, w)`` applied.  Pass it back with the next observation.
    ``state=None``, and rows with ``episode_start`` true, start from the current measurement with
    ``x3^ = 0``, ``v_l^ = s``, ``w_l^ = 0``.  Gains are designed per slot (read from the
    observation) and cached, so one instance serves followers with different slots.
    """

    def __init__(
        self,
        *,
        method: str = "place",
        poles: tuple[float, ...] | np.ndarray = DEFAULT_POLES,
        Q: np.ndarray | None = None,
        R: np.ndarray | None = None,
        observer_method: str = "place",
        observer_poles: tuple[float, ...] | np.ndarray = DEFAULT_OBSERVER_POLES,
        W: np.ndarray | None = None,
        V: np.ndarray | None = None,
        observer_model: str = "nonlinear",
        feedforward: bool = True,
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
    ):
        self.params = EnvParameters(delta=delta, zeta=zeta, r_min=r_min, r_max=r_max, v_max=v_max,
                                    w_max=w_max, dt=dt, s=s, sensing=sensing,
                                    leader_velocity=leader_velocity, slots=slots)
        p = self.params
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
        self.method, self.poles, self.Q, self.R = method, poles, Q, R
        self.observer_method, self.observer_poles, self.W, self.V = observer_method, observer_poles, W, V
        self.observer_model = observer_model
        self.feedforward = bool(feedforward)
        self.layout = ObservationLayout(p.sensing, p.leader_velocity)
        self._designs: dict[tuple[float, float], LinearDesign] = {}
        for slot in p.slots:  # design (and check) every configured slot now
            self.design(np.asarray(slot) * p.zeta)

    @classmethod
    def from_env(cls, env: Any, **options: Any) -> ObserverLinearPolicy:
        """Build from ``env``'s config (Gymnasium env or wrapper, vector env, PettingZoo env, SB3
        VecEnv, or a ``WorldConfig``); ``options`` are constructor keywords and override the
        env-derived ones (``s`` is ``config.maneuver.nominal_speed``, ``slots`` ``config.slots``)."""
        params = EnvParameters.from_env(env)
        return cls(**{**{k: getattr(params, k) for k in _ENV_FIELDS}, **options})

    def design(self, x_star: np.ndarray) -> LinearDesign:
        """The (cached) design at the slot ``x_star = (x1*, x2*)`` in metres."""
        key = (round(float(x_star[0]), 9), round(float(x_star[1]), 9))
        found = self._designs.get(key)
        if found is not None:
            return found
        p = self.params
        x_star = np.array(key)
        A, B, C = linearize(x_star, p.s, p.delta)
        if not is_stabilizable(A, B):
            raise ValueError(f"the linearisation at slot {key}, s = {p.s} is not stabilisable")
        if not is_observable(A, C):
            raise ValueError(f"the linearisation at slot {key}, s = {p.s} is not observable")
        K = discrete_state_feedback_gain(A, B, p.dt, self.method, poles=self.poles, Q=self.Q, R=self.R,
                                         feedforward=self.feedforward)
        L = discrete_observer_gain(A, C, p.dt, self.observer_method, poles=self.observer_poles,
                                   W=self.W, V=self.V)
        xa_star, u_star = equilibrium(x_star, p.s, p.delta)
        Ad, Bd = zoh_discretize(A, B, p.dt)
        d = LinearDesign(x_star=x_star, xa_star=xa_star, u_star=u_star, A=A, B=B, C=C, K=K, L=L,
                         Ad=Ad, Bd=Bd)
        radius = np.max(np.abs(np.linalg.eigvals(d.closed_loop(p.dt))))
        if not radius < 1.0:
            raise ValueError(
                f"the sampled loop at slot {key}, dt = {p.dt} is unstable (spectral "
                f"radius {radius:.4f}); choose slower poles or a smaller dt"
            )
        self._designs[key] = d
        return d

    def _gains(self, x_star: np.ndarray) -> dict[str, np.ndarray]:
        """Per-row stacks of the design arrays for slots ``(B, 2)`` (metres), ``B >= 1``."""
        # one design per distinct slot (usually one for all rows), then gathered per row
        slots, row_of = np.unique(np.round(x_star, 9), axis=0, return_inverse=True)
        designs = [self.design(slot) for slot in slots]
        return {name: np.stack([getattr(d, name) for d in designs])[row_of.ravel()]
                for name in ("xa_star", "u_star", "K", "L", "Ad", "Bd")}

    def initial_estimate(self, y: np.ndarray) -> np.ndarray:
        """The estimate ``(x1, x2, 0, s, 0)`` from measurements ``y`` ``(B, 2)`` (metres)."""
        xa = np.zeros(y.shape[:-1] + (5,))
        xa[..., :2] = y
        xa[..., 3] = self.params.s
        return xa

    def step(self, obs: np.ndarray, state: np.ndarray, fresh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One observer update and control for ``(B, D)`` observations and ``(B, 7)`` states.

        Returns physical ``(v, w)`` ``(B, 2)`` (before saturation) and the updated estimates
        ``(B, 5)``.  Rows in ``fresh`` start from :meth:`initial_estimate`.
        """
        p = self.params
        if obs.shape[0] == 0:
            return np.zeros((0, 2)), np.zeros((0, 5))
        y = p.zeta * self.layout.take(obs, "p1", "p2")
        g = self._gains(p.zeta * self.layout.take(obs, "p1_star", "p2_star"))
        xa, u_prev = state[:, :5].copy(), state[:, 5:7]
        if self.observer_model == "nonlinear":
            pred = augmented_step(xa, u_prev, p.s, p.delta, p.dt)
        else:
            dev = xa - g["xa_star"]
            pred = g["xa_star"] + np.einsum("bij,bj->bi", g["Ad"], dev) + np.einsum(
                "bij,bj->bi", g["Bd"], u_prev - g["u_star"])
        innovation = y - pred[:, :2]
        est = pred + np.einsum("bij,bj->bi", g["L"], innovation)
        est = np.where(fresh[:, None], self.initial_estimate(y), est)
        est[:, 2] = wrap_angle(est[:, 2])
        dev = est - g["xa_star"]
        dev[:, 2] = wrap_angle(dev[:, 2])
        u = g["u_star"] - np.einsum("bij,bj->bi", g["K"], dev)
        return u, est

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        """SB3's interface: observation ``(D,)``, ``(B, D)`` or ``{agent: (D,)}`` -> normalised
        actions (float32) and the new ``state`` (``(7,)``, ``(B, 7)`` or a dict), see the class
        docstring."""
        batch = Batch(observation, self.layout.size)
        rows, fresh = batch.state_rows(state, STATE_SIZE)
        fresh = fresh | batch.start_rows(episode_start)
        u, est = self.step(batch.obs, rows, fresh)
        p = self.params
        action = velocity_to_action(u, p.v_max, p.w_max)
        applied = action_to_velocity(action, p.v_max, p.w_max)
        return batch.out(action), batch.out(np.concatenate([est, applied], axis=-1))

    def __repr__(self) -> str:
        return (f"ObserverLinearPolicy(method={self.method!r}, poles={tuple(self.poles)}, "
                f"observer_model={self.observer_model!r}, delta={self.params.delta}, "
                f"s={self.params.s}, dt={self.params.dt})")
