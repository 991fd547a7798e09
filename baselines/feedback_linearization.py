"""Controller 1 of the paper (Sec. IV-A): input/output feedback linearisation + navigation function.

Every formula is in :mod:`vfl_env.sim`; this module only wires them to the env's observation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.common import DEFAULTS, Batch, EnvParameters, GapModel, ObservationLayout, config_of
from vfl_env.sim.actions import action_to_velocity, velocity_to_action
from vfl_env.sim.kinematics import wrap_angle
from vfl_env.sim.linearization import augmented_rk4
from vfl_env.sim.navigation import navigation_gradient, navigation_gradient_unchecked
from vfl_env.sim.separation_bearing import check_separation, linearizing_input_unchecked, separation_bearing

__all__ = ["FeedbackLinearizationPolicy", "FEEDFORWARD_MODES"]

FEEDFORWARD_MODES = ("full", "speed", "none")

_ENV_FIELDS = ("delta", "zeta", "r_min", "r_max", "v_max", "w_max", "dt", "s", "sensing", "leader_velocity")


class FeedbackLinearizationPolicy:
    """The feedback-linearising controller of Sec. IV-A as an SB3-style policy.

    Per step and per follower, from the measurement ``(p1, p2, phi)`` (``sensing="pose"``):

    1. ``x = (zeta p1, zeta p2, phi)`` (metres; image-plane ``p = x / zeta``) and the slot
       ``x* = (zeta p1*, zeta p2*, 0)`` with ``(p1*, p2*)`` read from the observation;
    2. separation and bearing ``z = h(x)[:2]``, ``z* = h(x*)[:2]`` with ERRATA's bearing
       ``psi = atan2(x2, x1) - x3`` (:func:`~vfl_env.sim.separation_bearing.separation_bearing`);
    3. ``u~ = -K grad phi(z)`` with the navigation function of Sec. IV-A on the annulus
       ``(zeta r_min, zeta r_max)`` (:func:`~vfl_env.sim.navigation.navigation_gradient`, gains
       ``k1``, ``k2``); a measured separation outside the open annulus (only possible with noise, or
       in the step an episode ends) is clamped to just inside it, where the gradient is bounded;
    4. ``u = F^-1 (u~ - G d^)`` (:func:`~vfl_env.sim.separation_bearing.linearizing_input`), then the
       env's own saturating map to the normalised action
       (:func:`~vfl_env.sim.actions.velocity_to_action`).

    ``feedforward`` chooses ``d^``:

    - ``"full"``: the leader's ``(v, w)`` from the observation; needs ``leader_velocity="known"``.
      Then ``(r, psi)' = -K grad phi`` exactly (eq. 22-23);
    - ``"speed"``: ``d^ = (s, 0)``: only the nominal speed is known, an unannounced turn is a
      disturbance (the paper's Sec. V setting);
    - ``"none"``: ``u = F^-1 u~`` (eq. 24), the leader-to-formation-stable variant: the leader's
      velocity enters as the bounded disturbance ``G d`` and the error is only bounded.

    The law needs ``delta != 0`` (``det F = delta / r``) and, for stable internal dynamics of
    ``x3``, ``delta * s > 0`` (linearised ``x3' = -(s / delta) x3``, ERRATA): the camera ahead of
    the axle of a forward-moving follower.  Both are checked at construction (``ValueError`` naming
    ``delta`` and ``s``), as are ``sensing="pose"`` (the bearing needs ``phi``) and, for ``"full"``,
    ``leader_velocity="known"``.

    Note that the law regulates ``(r, psi)``, a slot fixed in the *leader's* frame, whereas the
    env scores the *image-plane* error ``|p - p*|`` in the follower's frame.  In a steady turn
    the two differ: with ``(r, psi) = z*`` the follower's heading lags the leader's by the
    internal-dynamics equilibrium ``x3 != 0``, which rotates the leader's image by ``x3``.

    Defaults ``k1 = 2``, ``k2 = 1``, ``gain = 3`` (reviewed against measurements and kept; numbers from
    ``python -m agents.baseline_report``, ``docs/baselines.md``): at the default slot ``(1.5, 1.0)`` the
    linearised rates of ``(r, psi)`` are about ``4.2`` and ``3`` 1/s, at most 0.26 per control period
    at the slowest training ``dt = 0.0625``; the internal dynamics ``x3' = -(s / delta) x3`` stay
    stable for every ``s > 0`` (1.5 1/s at 0.3 m/s).  Noise-free these gains hold the bearing best
    (paper maneuver, ``dt = 0.05``, from 5 s: bearing RMS 0.044 rad against 0.087 with a bearing gain of
    1.5) with the turn rate at ``w_max`` on under 1 % of the steps.  The price is noise: ``phi``'s noise
    (about 0.1 rad at 1 px) enters the bearing directly and ``F^-1`` scales the bearing command by
    ``r / delta``, so at 1 px the turn rate sits at ``w_max`` on about a third of the steps (14 % with
    a bearing gain of 2, 4 % with 1.5).  The image-plane error, which the env scores, moves the other
    way (a looser bearing loop lets the heading lag less in a turn); ``fl-tuned`` (``vfl tune
    --policy fl``) is the trade-off chosen on the training distribution for that score.  The policy is
    stateless: ``state`` is passed through unchanged, and ``predict`` is one numpy pass over all rows
    (each row's slot read from its observation).

    **Reality gap** (``docs/baselines.md``).  ``latency_steps`` ``L``, ``actuator_tau`` and
    ``accel_max`` are the delay and actuator the law compensates (all 0 by default: the nominal,
    stateless law, bit for bit; ``from_env(env, compensate=True)`` takes the env config's values).
    With ``L > 0`` the measured relative state is predicted forward over the delay (eq. 19, one RK4
    step per period, the velocities applied since, the leader at ``d^`` or ``(s, 0)``); with a lag
    the law's velocity is inverted through the nominal lag.  ``state`` then holds the modelled
    applied velocities of the last ``max(L, 1)`` steps and, with ``L > 0``, the steps predicted
    ahead (:attr:`state_size` entries per row).

    Construct with :meth:`from_env` (reads the config of any vfl_env env kind) or with explicit
    parameters (units and defaults as :class:`~vfl_env.sim.config.WorldConfig`; ``s`` is the
    leader's nominal speed in m/s, ``dt`` the control period, used only when compensating).
    """

    def __init__(
        self,
        *,
        feedforward: str = "speed",
        k1: float = 2.0,
        k2: float = 1.0,
        gain: float | np.ndarray = 3.0,
        delta: float = DEFAULTS.delta,
        zeta: float = DEFAULTS.zeta,
        r_min: float = DEFAULTS.r_min,
        r_max: float = DEFAULTS.r_max,
        v_max: float = DEFAULTS.v_max,
        w_max: float = DEFAULTS.w_max,
        s: float = DEFAULTS.maneuver.nominal_speed,
        sensing: str = "pose",
        leader_velocity: str = DEFAULTS.leader_velocity,
        dt: float = DEFAULTS.dt,
        latency_steps: int = 0,
        actuator_tau: float | tuple[float, float] = (0.0, 0.0),
        accel_max: float | tuple[float, float] = (0.0, 0.0),
    ):
        """(Over ~60 lines: one check per keyword, then every configured slot checked against the
        annulus, so that a bad setting fails here and not at the first step.)"""
        self.params = EnvParameters(delta=delta, zeta=zeta, r_min=r_min, r_max=r_max, v_max=v_max,
                                    w_max=w_max, dt=dt, s=s, sensing=sensing, leader_velocity=leader_velocity)
        p = self.params
        self.gap = GapModel(p.dt, latency_steps, actuator_tau, accel_max)
        lat = self.gap.latency_steps
        #: the width of one row of ``state`` when compensating (the velocities applied over the last
        #: ``max(L, 1)`` steps, and with latency the number of steps predicted ahead); 0: stateless
        self.state_size = (2 * max(lat, 1) + (1 if lat else 0)) if self.gap.active else 0
        if feedforward not in FEEDFORWARD_MODES:
            raise ValueError(f"feedforward must be one of {FEEDFORWARD_MODES}, got {feedforward!r}")
        if p.delta == 0.0:
            raise ValueError(
                f"delta = {p.delta!r}: feedback linearization needs the camera off the follower's "
                "spinning point (delta != 0); det F = delta / r vanishes at delta = 0"
            )
        if p.delta * p.s <= 0.0:
            raise ValueError(
                f"delta = {p.delta!r}, s = {p.s!r}: feedback linearization needs delta * s > 0 (the "
                "camera ahead of the axle of a follower moving forward with the leader's nominal "
                "speed s); otherwise the internal dynamics x3' = -(s / delta) x3 are not stable"
            )
        if p.sensing != "pose":
            raise ValueError(
                f"sensing = {p.sensing!r}: feedback linearization needs sensing='pose' (p1, p2, phi); "
                "the bearing psi = atan2(x2, x1) - x3 needs the leader's orientation phi"
            )
        if feedforward == "full" and p.leader_velocity != "known":
            raise ValueError(
                f"leader_velocity = {p.leader_velocity!r}: feedforward='full' needs the leader's "
                "(v, w) in the observation (leader_velocity='known'); use feedforward='speed' or "
                "'none' otherwise"
            )
        K = np.asarray(gain, dtype=float)
        if K.shape == ():
            K = K * np.eye(2)
        if K.shape != (2, 2) or not np.all(np.isfinite(K)) or np.any(np.linalg.eigvalsh(K + K.T) <= 0):
            raise ValueError(
                f"gain = {gain!r} must be a number > 0 or a 2x2 matrix K with K + K^T positive "
                "definite (so that u~ = -K grad phi decreases phi)"
            )
        self.feedforward = feedforward
        self.k1, self.k2, self.gain = float(k1), float(k2), K
        self.layout = ObservationLayout(p.sensing, p.leader_velocity)
        self._annulus = (p.zeta * p.r_min, p.zeta * p.r_max)
        self._speed = np.array([p.s, 0.0])
        self._speed.setflags(write=False)
        self._rows: tuple[np.ndarray, np.ndarray] | None = None
        # validates k1, k2 and that every configured slot lies inside the annulus
        z_star = self._z_star(np.asarray(p.slots))
        navigation_gradient(z_star, z_star, *self._annulus, self.k1, self.k2)

    @classmethod
    def from_env(cls, env: Any, compensate: bool = False, **options: Any) -> FeedbackLinearizationPolicy:
        """Build from ``env``'s config (Gymnasium env or wrapper, vector env, PettingZoo env, SB3
        VecEnv, or a ``WorldConfig``); ``options`` are constructor keywords and override the
        env-derived ones (``s`` is ``config.maneuver.nominal_speed``).  ``compensate=True`` tells the
        law the config's nominal ``latency_steps``, ``actuator_tau`` and ``accel_max`` (0 for a
        config without them); by default it is the nominal law, whatever the env does."""
        if not isinstance(compensate, (bool, np.bool_)):
            raise ValueError(f"compensate must be True or False, got {compensate!r}")
        config = config_of(env)
        params = EnvParameters.from_config(config)
        derived = {k: getattr(params, k) for k in _ENV_FIELDS}
        if compensate:
            derived.update(GapModel.options_from(config))
        return cls(**{**derived, **options})

    def _z_star(self, p_star: np.ndarray) -> np.ndarray:
        x_star = np.zeros(p_star.shape[:-1] + (3,))
        x_star[..., :2] = self.params.zeta * p_star
        return separation_bearing(x_star)[..., :2]

    def _slot_rows(self, p_star: np.ndarray) -> np.ndarray:
        """``z* = h(x*)[:2]`` per row for image-plane slots ``p_star (B, 2)``, kept and reused while
        the rows' slots stay the same (a slot changes only when an episode starts)."""
        last = self._rows
        if last is not None and last[0].shape == p_star.shape and np.array_equal(last[0], p_star):
            return last[1]
        z_star = self._z_star(p_star)
        lo, hi = self._annulus
        outside = ~((z_star[:, 0] > lo) & (z_star[:, 0] < hi))
        if outside.any():
            raise ValueError(
                f"the slot (p1*, p2*) = {tuple(p_star[outside][0].tolist())} of the observation (and "
                f"{int(outside.sum()) - 1} more) has separation z_star[0] = "
                f"{float(z_star[outside][0, 0])!r}, not strictly inside the annulus "
                f"(zeta r_min, zeta r_max) = ({lo}, {hi})"
            )
        z_star.setflags(write=False)
        self._rows = (p_star.copy(), z_star)
        return z_star

    def velocity(self, obs: np.ndarray) -> np.ndarray:
        """Physical ``(v_f, w_f)`` ``(B, 2)`` for observations ``(B, D)``, before saturation (the
        nominal law, on the measured relative state)."""
        return self._law(self._measured(obs), obs)

    def _measured(self, obs: np.ndarray) -> np.ndarray:
        """The measured relative state ``x = (zeta p1, zeta p2, phi)`` ``(B, 3)``."""
        x = self.layout.take(obs, "p1", "p2", "phi")
        x[:, :2] *= self.params.zeta
        return x

    def _leader(self, obs: np.ndarray) -> np.ndarray | None:
        """``d^`` of the feed-forward (see the class docstring): ``(B, 2)``, ``(2,)`` (the same
        ``(s, 0)`` for every row) or None."""
        if self.feedforward == "full":
            return self.layout.take(obs, "v_leader", "w_leader")
        if self.feedforward == "speed":
            return self._speed
        return None

    def _law(self, x: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """``u = F^-1 (-K grad phi(z) - G d^)`` at finite relative states ``x (B, 3)`` (slots from
        ``obs``, already checked finite).

        The inputs of :func:`~vfl_env.sim.navigation.navigation_gradient` and
        :func:`~vfl_env.sim.separation_bearing.linearizing_input` are checked here once for the
        batch (``r > 0``; ``z1`` is clamped into the annulus; the slots are checked when they change,
        ``k1``, ``k2``, ``delta`` at construction), and their unchecked forms do the arithmetic."""
        p = self.params
        y = separation_bearing(x)
        r = check_separation(y[:, 0].copy())
        z = y[:, :2]
        lo, hi = self._annulus
        margin = 1e-6 * (hi - lo)
        z[:, 0] = np.clip(z[:, 0], lo + margin, hi - margin)
        z_star = self._slot_rows(self.layout.take(obs, "p1_star", "p2_star"))
        grad = navigation_gradient_unchecked(z, z_star, lo, hi, self.k1, self.k2)
        u_tilde = -np.einsum("ij,bj->bi", self.gain, grad)
        return linearizing_input_unchecked(x, r, u_tilde, self._leader(obs), p.delta)

    def _gap_step(self, obs: np.ndarray, state: Any, batch: Batch,
                  episode_start: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` of a compensating policy: normalised actions and states ``(B, W)``.

        The measured relative state (of the frame ``L`` steps old, or the reset frame in an
        episode's first ``L`` steps) is predicted forward over the ``c = min(k, L)`` steps since the
        frame with the velocities the follower applied (the relative kinematics, eq. 19, one RK4
        step per period, the leader moving with ``d^``, or ``(s, 0)`` without a feed-forward); the
        law acts on that prediction.  With an actuator lag the law's velocity ``u_d`` is inverted
        through the nominal lag, ``u = (u_d - e^(-dt/tau) a) / (1 - e^(-dt/tau))`` from the applied
        ``a``, so that the velocity the follower applies is ``u_d`` unless the command saturates.
        """
        p, gap = self.params, self.gap
        lat, n = gap.latency_steps, batch.n
        rows, fresh = batch.state_rows(state, self.state_size)
        if not np.all(np.isfinite(rows)):
            raise ValueError(f"state must be finite (no NaN or inf), got {state!r}")
        fresh = fresh | batch.start_rows(episode_start)
        size = max(lat, 1)
        history = rows[:, : 2 * size].reshape(n, size, 2).copy()
        history[fresh] = 0.0  # the actuator rests at a reset
        x = self._measured(obs)
        if lat:
            ahead = np.where(fresh, 0, np.minimum(rows[:, -1] + 1, lat))
            d = self._leader(obs)
            d = np.broadcast_to(self._speed if d is None else d, (n, 2))
            xa = np.concatenate([x, d], axis=-1)
            for i in range(lat):  # rows predict over their last `ahead` steps
                moving = i >= lat - ahead
                if moving.any():
                    xa = np.where(moving[:, None], augmented_rk4(xa, history[:, i], p.s, p.delta, p.dt,
                                                                 "random_walk"), xa)
            x = xa[:, :3].copy()
            x[:, 2] = wrap_angle(x[:, 2])
        u = self._law(x, obs)
        act = gap.actuator
        applied = history[:, -1]
        if act.lagged.any():
            u = np.where(act.lagged, (u - act.lag * applied) / act.gain, u)
        action = velocity_to_action(u, p.v_max, p.w_max)
        now = act.apply(applied, action_to_velocity(action, p.v_max, p.w_max))
        parts = [history[:, 1:].reshape(n, 2 * (size - 1)), now]
        if lat:
            parts.append(ahead[:, None].astype(float))
        return action, np.concatenate(parts, axis=-1)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        """SB3's interface: observation ``(D,)``, ``(B, D)`` or ``{agent: (D,)}`` -> normalised
        actions of the same form (float32), and ``state``: unchanged for the nominal law (it is
        static), the applied-velocity history ``(B, state_size)`` when compensating."""
        batch = Batch(observation, self.layout.size)
        if self.gap.active:
            action, new = self._gap_step(batch.obs, state, batch, episode_start)
            return batch.out(action), batch.out(new)
        u = self.velocity(batch.obs)
        action = velocity_to_action(u, self.params.v_max, self.params.w_max)
        return batch.out(action), state

    def __repr__(self) -> str:
        return (f"FeedbackLinearizationPolicy(feedforward={self.feedforward!r}, k1={self.k1}, "
                f"k2={self.k2}, delta={self.params.delta}, s={self.params.s}"
                + (f", dt={self.params.dt}, latency_steps={self.gap.latency_steps}, actuator_tau="
                   f"{self.gap.actuator.tau}, accel_max={self.gap.actuator.accel_max}"
                   if self.gap.active else "") + ")")
