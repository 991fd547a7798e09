"""The observer-based linear controller of Sec. IV-B on the corrected kinematics, any ``delta``.

The relative state is augmented with the leader velocities, ``xa = (x1, x2, x3, v_l, w_l)``, with one
of two leader models (:data:`LEADER_MODELS`)::

    (x1, x2, x3)' = corrected eq. 19 with d = (x4, x5)
    "decaying"     x4' = -(x4 - s),   x5' = -x5      (eq. 26 with a = 0: the paper's model)
    "random_walk"  x4' = 0,           x5' = 0        (constant velocities driven by process noise)
    y = (x1, x2), or (x1, x2, x3) when the leader's orientation phi = x3 is measured

At the slot ``(x1*, x2*)`` the equilibrium is ``xa* = (x1*, x2*, 0, s, 0)``, ``u* = (s, 0)`` for
every ``delta`` (with ``w_f = 0`` the ``delta`` term of eq. 19 drops out).  The linearisation
(ERRATA, "Linearisation", generalised) is::

    A = [[0, 0, 0,  1,  0],        B = [[-1,  x2*          ],      C = [I_2, 0_{2x3}]
         [0, 0, s,  0,  0],             [ 0, -(x1* + delta)],
         [0, 0, 0,  0,  1],             [ 0, -1            ],
         [0, 0, 0, -1,  0],             [ 0,  0            ],
         [0, 0, 0,  0, -1]]             [ 0,  0            ]]

(with ``"random_walk"`` the two ``-1`` entries are 0).  ``A`` does not depend on ``delta``; only
``B[1, 1]`` does.  The block ``(A_c, B_c)`` of ``(x1, x2, x3)`` is controllable and ``(A, C)``
observable exactly when ``s != 0`` (for every slot and ``delta``, with either output); the leader
states are uncontrollable (the leader is not ours to steer): at -1 with ``"decaying"`` (so ``(A, B)``
is stabilisable), at 0 with ``"random_walk"`` (eigenvalue 1 of the sampled model, so ``(A, B)`` is not
stabilisable).  The design therefore treats the leader states as an exogenous block: ``K_c`` is
designed on ``(A_c, B_c)`` alone and ``K_12`` is the regulator-equation feed-forward, which depends
only on ``A_c, A_12, B_c`` and so is the same for both models; the loop is stable when the regulated
modes ``eig(Ad_c - Bd_c K_c)`` and the observer's ``eig(Ad - L C Ad)`` lie inside the unit circle
(:func:`loop_radius`).  The design helpers refuse ``s = A[1, 2] = 0``.

Why the gains must come from a cost rather than fixed poles: ``z = x2 - (x1* + delta) x3`` obeys
``z' = s x3`` whatever the input, so the leader's lateral offset can only be corrected through the
heading, at a rate proportional to ``s``.  Fixed closed-loop poles then need gains that grow like
``1 / s`` (and fixed observer poles estimate ``x3`` and ``w_l`` from ``x2`` with gains like
``1 / s^2``); an LQR (and a Kalman observer) lets the slow direction slow down with ``s`` instead and
keeps the gains bounded.

Deviations are ``x~ = xa - xa*``, ``u~ = u - u*``; the control law is ``u~ = -K x~`` on the
observer estimate ``x^' = A x^ + B u~ + L (y - x*_{1,2} - C x^)``.

For a controller run at a sampling period ``dt`` through a zero-order hold (as the envs do),
:func:`discrete_state_feedback_gain` and :func:`discrete_observer_gain` design on the exact
sampled model (continuous poles ``p`` placed at ``exp(p dt)``), :func:`sampled_closed_loop` is the
resulting linear loop, and :func:`augmented_step` is the nonlinear model's prediction over ``dt``
(:func:`augmented_rk4`, one unchecked RK4 step, is its implementation and the baselines' hot path).

(Over ~400 lines: the paper's linearisation and its discretisation, with the equations each function
implements, are one derivation read top to bottom.)
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from vfl_env.sim.kinematics import relative_dynamics

__all__ = [
    "LEADER_MODELS",
    "augmented_dynamics",
    "equilibrium",
    "linearize",
    "steady_formation",
    "is_stabilizable",
    "is_observable",
    "state_feedback_gain",
    "observer_gain",
    "zoh_discretize",
    "regulator_equations",
    "discrete_state_feedback_gain",
    "discrete_observer_gain",
    "sampled_closed_loop",
    "loop_radius",
    "augmented_step",
    "augmented_rk4",
]

#: the leader-velocity models of the augmented state (see the module docstring)
LEADER_MODELS = ("decaying", "random_walk")


def _check_leader_model(leader_model: str) -> None:
    if leader_model not in LEADER_MODELS:
        raise ValueError(f"leader_model must be one of {LEADER_MODELS}, got {leader_model!r}")

def _place(A: np.ndarray, B: np.ndarray, poles: np.ndarray, name: str) -> np.ndarray:
    """``scipy.signal.place_poles(A, B, poles).gain_matrix``, its refusals re-raised naming ``name``."""
    try:
        import scipy.signal  # here, not at import: scipy.signal alone takes about 1 s to import

        return scipy.signal.place_poles(A, B, poles).gain_matrix
    except ValueError as exc:
        raise ValueError(f"{name} = {np.round(poles, 6).tolist()} cannot be placed: {exc}") from exc


_N_C = 3  # size of the controllable block (x1, x2, x3) of eq. 30


def augmented_dynamics(
    xa: np.ndarray, u: np.ndarray, s: float, delta: float, leader_model: str = "decaying"
) -> np.ndarray:
    """``f~(xa, u)`` of eq. 27 with ``a = 0``: corrected eq. 19 plus a leader model.

    ``xa = (x1, x2, x3, v_l, w_l)`` is ``(..., 5)``, ``u = (v_f, w_f)`` is ``(..., 2)``; returns
    ``(..., 5)``: rows 1-3 are :func:`~vfl_env.sim.kinematics.relative_dynamics` with
    ``d = (x4, x5)``, then ``x4' = -(x4 - s)`` and ``x5' = -x5`` (``leader_model="decaying"``, eq. 26)
    or ``x4' = x5' = 0`` (``"random_walk"``).
    """
    _check_leader_model(leader_model)
    xa = np.asarray(xa, dtype=float)
    u = np.asarray(u, dtype=float)
    out = np.empty(np.broadcast_shapes(xa.shape, u.shape[:-1] + (5,)))
    out[..., :3] = relative_dynamics(xa[..., :3], u, xa[..., 3:5], delta)
    if leader_model == "decaying":
        out[..., 3] = -(xa[..., 3] - s)
        out[..., 4] = -xa[..., 4]
    else:
        out[..., 3:5] = 0.0
    return out


def equilibrium(x_star: np.ndarray, s: float, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """``(xa*, u*) = ((x1*, x2*, 0, s, 0), (s, 0))`` for the slot ``x_star = (x1*, x2*)``.

    Setting eq. 19 to zero with ``x3 = 0``, ``d = (s, 0)``: row 3 gives ``w_f = 0``, then row 2
    (``-(x1* + delta) w_f = 0``) holds and row 1 gives ``v_f = s``.  So ``u* = (s, 0)`` for every
    ``delta``, as in the paper's ``delta = 0`` case.  ``x_star`` is ``(..., 2)`` and ``s`` a scalar
    or an array broadcasting with its leading axes; results are ``(..., 5)`` and ``(..., 2)``.
    ``delta`` is accepted for symmetry with :func:`linearize`; it does not enter.
    """
    x_star = np.asarray(x_star, dtype=float)
    s = np.asarray(s, dtype=float)
    shape = np.broadcast_shapes(x_star.shape[:-1], s.shape)
    xa = np.zeros(shape + (5,))
    xa[..., :2] = x_star
    xa[..., 3] = s
    u = np.zeros(shape + (2,))
    u[..., 0] = s
    return xa, u


#: the largest |sin x3| :func:`steady_formation` returns (|x3| <= 64 deg): beyond it no steady turn
#: holds the slot with a forward-moving follower, and the law aims at the nearest one that does
STEADY_SIN_LIMIT = 0.9


def steady_formation(
    x_star: np.ndarray, v_l: np.ndarray, w_l: np.ndarray, delta: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(x3_ss, u_ss)``: the exact rest point of the corrected eq. 19 at the slot for a leader
    moving with *constant* ``(v_l, w_l)`` (a steady turn of the whole formation).

    Setting eq. 19 to zero with ``(x1, x2) = x*``: row 3 gives ``w_f = w_l``, row 2
    ``v_l sin x3 = (x1* + delta) w_l`` and row 1 ``v_f = v_l cos x3 + x2* w_l``.  So
    ``x3_ss = asin((x1* + delta) w_l / v_l)`` and ``u_ss = (v_l cos x3_ss + x2* w_l, w_l)``.  Its
    linearisation about ``(v_l, w_l) = (s, 0)`` is :func:`regulator_equations`' ``(Pi, Gamma)``; the
    exact form also holds for a leader speed far from the design speed ``s`` and in tight turns,
    where the linear feed-forward leaves a steady error (``docs/baselines.md``).  The sine is clipped
    to ``+-STEADY_SIN_LIMIT`` (and ``v_l`` to at least 1e-3 m/s in magnitude, keeping its sign).
    Shapes broadcast: ``x_star`` ``(..., 2)``, ``v_l`` and ``w_l`` ``(...)``; returns ``(...)`` and
    ``(..., 2)``.
    """
    x_star = np.asarray(x_star, dtype=float)
    v_l, w_l = np.asarray(v_l, dtype=float), np.asarray(w_l, dtype=float)
    v_safe = np.where(v_l >= 0.0, np.maximum(v_l, 1e-3), np.minimum(v_l, -1e-3))
    sin3 = np.clip((x_star[..., 0] + delta) * w_l / v_safe, -STEADY_SIN_LIMIT, STEADY_SIN_LIMIT)
    x3 = np.arcsin(sin3)
    u = np.stack(np.broadcast_arrays(v_l * np.cos(x3) + x_star[..., 1] * w_l, w_l), axis=-1)
    return x3, u


def linearize(
    x_star: np.ndarray, s: float, delta: float, leader_model: str = "decaying", measure_phi: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C) = (D_x f~, D_u f~, D_x h~)`` at :func:`equilibrium` (eqs. 29-30), analytic.

    From the corrected eq. 19: ``d x1'/d x4 = cos x3 = 1``, ``d x2'/d x3 = x4 cos x3 = s``,
    ``d x3'/d x5 = 1`` (all other state derivatives of rows 1-3 carry a factor ``w_f* = 0`` or
    ``sin x3* = 0``), and ``D_u`` of rows 1-3 is ``f(x*) = [[-1, x2*], [0, -(x1* + delta)],
    [0, -1]]``; see the module docstring for the matrices.  At ``delta = 0`` this is ERRATA's
    ``A, B``.  ``leader_model="random_walk"`` sets ``A[3, 3] = A[4, 4] = 0``; ``measure_phi=True``
    adds the output row ``x3`` (``C = [I_3, 0]``).  Shapes ``(..., 5, 5)``, ``(..., 5, 2)``,
    ``(..., 2 or 3, 5)`` over the broadcast leading axes of ``x_star`` ``(..., 2)`` and ``s``.
    ``s = 0`` is allowed here (the design helpers refuse it).
    """
    _check_leader_model(leader_model)
    xa, _ = equilibrium(x_star, s, delta)
    shape = xa.shape[:-1]
    A = np.zeros(shape + (5, 5))
    A[..., 0, 3] = 1.0
    A[..., 1, 2] = xa[..., 3]
    A[..., 2, 4] = 1.0
    if leader_model == "decaying":
        A[..., 3, 3] = -1.0
        A[..., 4, 4] = -1.0
    B = np.zeros(shape + (5, 2))
    B[..., 0, 0] = -1.0
    B[..., 0, 1] = xa[..., 1]
    B[..., 1, 1] = -(xa[..., 0] + delta)
    B[..., 2, 1] = -1.0
    n_out = 3 if measure_phi else 2
    C = np.zeros(shape + (n_out, 5))
    for i in range(n_out):
        C[..., i, i] = 1.0
    return A, B, C


def _pbh_ok(A: np.ndarray, M: np.ndarray, unstable_only: bool, tol: float, stack) -> bool:
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(stack([A, M]), 2))
    lam = np.linalg.eigvals(A)
    if unstable_only:
        lam = lam[lam.real >= -tol * scale]
    for value in lam:
        sv = np.linalg.svd(stack([value * np.eye(n) - A, M]), compute_uv=False)
        if sv[n - 1] <= tol * scale:
            return False
    return True


def is_stabilizable(A: np.ndarray, B: np.ndarray, tol: float = 1e-7) -> bool:
    """PBH test: ``rank [lambda I - A, B] = n`` for every eigenvalue of ``A`` with ``Re >= 0``.

    Rank is decided by the smallest singular value against ``tol * max(1, ||[A, B]||_2)``; the
    loose default absorbs the ``sqrt(eps)`` error of eigenvalues of defective matrices.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    return _pbh_ok(A, B, True, tol, np.hstack)


def is_observable(A: np.ndarray, C: np.ndarray, tol: float = 1e-7) -> bool:
    """PBH test: ``rank [lambda I - A; C] = n`` for every eigenvalue of ``A`` (``tol`` as above)."""
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    return _pbh_ok(A, C, False, tol, np.vstack)


def _check_speed(A: np.ndarray) -> None:
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] <= _N_C:
        raise ValueError(f"A must be a square matrix of the form (30), got shape {A.shape}")
    s = A[1, 2]
    if not np.isfinite(s) or s == 0.0:
        raise ValueError(
            f"s = A[1, 2] = {float(s)!r}: the leader's nominal speed must be nonzero. With s = 0 "
            "the linearisation is neither stabilisable (the relative heading x3, at eigenvalue 0, "
            "cannot be steered) nor observable (x3 and w_l never reach y = (x1, x2)): the leader "
            "has to move for the linear design to exist (Sec. IV-B, Brockett)"
        )


def state_feedback_gain(
    A: np.ndarray,
    B: np.ndarray,
    method: str = "place",
    *,
    poles: np.ndarray | None = None,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    feedforward: bool = True,
    C: np.ndarray | None = None,
) -> np.ndarray:
    """Gain ``K = [K_c, K_12]`` (shape ``(2, 5)``) for ``u~ = -K x~`` on the model (30).

    ``A, B`` must have the Kalman controllable form of eq. 30 (as :func:`linearize` returns):
    ``A = [[A_c, A_12], [0, A_22]]``, ``B = [[B_c], [0]]`` with the 3-state block
    ``(x1, x2, x3)`` controllable when ``s = A[1, 2] != 0`` (``A_22 = -I_2`` for the decaying leader
    model, ``0`` for the random walk).  The leader modes are uncontrollable (an exogenous block), so
    ``K_c`` is designed on ``(A_c, B_c)`` alone:

    - ``method="place"``: ``eig(A_c - B_c K_c) = poles`` (3 values, ``scipy.signal.place_poles``);
    - ``method="lqr"``: ``K_c = R^-1 B_c^T P`` with ``P`` from ``solve_continuous_are(A_c, B_c,
      Q, R)``; defaults ``Q = I_3``, ``R = I_2``.

    ``eig(A - B K)`` is then ``eig(A_c - B_c K_c)`` plus ``eig(A_22)`` whatever ``K_12`` is.
    ``K_12`` is a feed-forward of the leader-velocity deviations ``w = (v_l - s, w_l)``.  With
    ``feedforward=True`` it solves the regulator (Francis) equations for *constant* ``w``::

        A_c Pi + A_12 + B_c Gamma = 0,    C_c Pi + C_l = 0,    K_12 = -(K_c Pi + Gamma)

    so that ``u~ = -K_c (x~_c - Pi w) + Gamma w`` holds the output ``C x~`` (default ``C`` of eq.
    30, i.e. ``(x1, x2)``) at zero in steady state while the leader keeps a constant speed offset
    and turn rate (the paper's maneuver); the leader model's decay at -1 is only there for the
    observer.  For eq. 30, ``Gamma = [[1, x2*], [0, 1]]`` (``v_f = v_l + x2* w_l``,
    ``w_f = w_l``) and ``Pi`` sets ``x3 = (x1* + delta) w_l / s``.  Exact cancellation
    ``B_c K_12 = A_12`` is impossible in general (the ``w_l`` column of ``A_12`` is outside the
    range of ``B_c`` unless ``x1* = -delta``).  ``feedforward=False`` gives ``K_12 = 0``.

    Raises ``ValueError`` for ``s = A[1, 2] = 0``, a matrix not of the form (30), a missing or
    wrong-length ``poles``, or an unknown ``method``.
    """
    A, B = _eq30_form(A, B)
    A_c, B_c = A[:_N_C, :_N_C], B[:_N_C]
    if method == "place":
        _check_pole_count(poles)
        K_c = _place(A_c, B_c, np.asarray(poles), 'poles')
    elif method == "lqr":
        Q, R = _lqr_weights(Q, R, B.shape[-1])
        P = scipy.linalg.solve_continuous_are(A_c, B_c, Q, R)
        K_c = np.linalg.solve(R, B_c.T @ P)
    else:
        raise ValueError(f"method = {method!r}; expected 'place' or 'lqr'")
    return _with_leader_gain(K_c, A, B, C, feedforward)


def _eq30_form(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``A, B`` as float arrays, checked: ``s != 0`` and the Kalman controllable form of eq. 30."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    _check_speed(A)
    n, m = A.shape[0], B.shape[-1]
    if B.shape != (n, m) or np.any(A[_N_C:, :_N_C] != 0.0) or np.any(B[_N_C:] != 0.0):
        raise ValueError("A, B are not in the Kalman controllable form of eq. 30")
    if not is_stabilizable(A[:_N_C, :_N_C], B[:_N_C]):
        raise ValueError("the block (A_c, B_c) of (x1, x2, x3) is not stabilisable")
    return A, B


def _check_pole_count(poles: np.ndarray | None) -> None:
    if poles is None or np.size(poles) != _N_C:
        raise ValueError(f"method='place' needs poles with {_N_C} values, got {poles!r}")


def _lqr_weights(Q: np.ndarray | None, R: np.ndarray | None, m: int) -> tuple[np.ndarray, np.ndarray]:
    """LQR weights, defaults ``Q = I_3`` (the controllable block) and ``R = I_m``."""
    Q = np.eye(_N_C) if Q is None else np.asarray(Q, dtype=float)
    R = np.eye(m) if R is None else np.asarray(R, dtype=float)
    return Q, R


def _with_leader_gain(
    K_c: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray | None, feedforward: bool
) -> np.ndarray:
    """``[K_c, K_12]``: the leader-velocity columns from the regulator equations, or zero."""
    if not feedforward:
        return np.hstack([K_c, np.zeros((K_c.shape[0], A.shape[0] - _N_C))])
    Pi, Gamma = regulator_equations(A, B, C)
    return np.hstack([K_c, -(K_c @ Pi + Gamma)])


def regulator_equations(
    A: np.ndarray, B: np.ndarray, C: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(Pi, Gamma)`` solving the regulator (Francis) equations of the model (30) for constant ``w``::

        A_c Pi + A_12 + B_c Gamma = 0,    C_c Pi + C_l = 0

    i.e. with the leader-velocity deviations ``w = (v_l - s, w_l)`` held constant, the input
    ``u~ = Gamma w`` keeps ``x~_c = Pi w`` at rest with zero output ``C x~``.  ``Pi`` is ``(3, 2)``,
    ``Gamma`` ``(2, 2)``; for eq. 30 ``Gamma = [[1, x2*], [0, 1]]`` and ``Pi`` is zero except
    ``Pi[2, 1] = (x1* + delta) / s``.  Because the rest point is an equilibrium of the
    continuous model with constant ``u~`` and ``w``, the same ``(Pi, Gamma)`` serve a sampled
    (zero-order-hold) design.  ``C`` defaults to eq. 30's ``[I_2, 0]``.  Raises ``ValueError``
    for ``s = A[1, 2] = 0`` or a wrongly shaped ``C``.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    _check_speed(A)
    n, m = A.shape[0], B.shape[-1]
    C = np.hstack([np.eye(m), np.zeros((m, n - m))]) if C is None else np.asarray(C, dtype=float)
    if C.shape != (m, n):
        raise ValueError(f"C must have shape {(m, n)} (as many outputs as inputs), got {C.shape}")
    A_c, A_12, B_c = A[:_N_C, :_N_C], A[:_N_C, _N_C:], B[:_N_C]
    rosenbrock = np.block([[A_c, B_c], [C[:, :_N_C], np.zeros((m, m))]])
    rhs = -np.vstack([A_12, C[:, _N_C:]])
    try:
        sol = np.linalg.solve(rosenbrock, rhs)
    except np.linalg.LinAlgError as err:
        raise ValueError("the regulator equations have no solution (a zero at s = 0)") from err
    return sol[:_N_C], sol[_N_C:]


def observer_gain(
    A: np.ndarray,
    C: np.ndarray,
    method: str = "place",
    *,
    poles: np.ndarray | None = None,
    W: np.ndarray | None = None,
    V: np.ndarray | None = None,
) -> np.ndarray:
    """Gain ``L`` (shape ``(5, 2)``) of the full-order Luenberger observer on the model (30).

    The observer is ``x^' = A x^ + B u~ + L (y~ - C x^)``; its error obeys ``e' = (A - L C) e``.

    - ``method="place"``: ``eig(A - L C) = poles`` (5 values, each repeated at most twice),
      by ``scipy.signal.place_poles`` on the dual pair ``(A^T, C^T)``;
    - ``method="lqe"``: the steady-state Kalman gain ``L = P C^T V^-1`` with ``P`` from
      ``solve_continuous_are(A^T, C^T, W, V)``; ``W`` (process) and ``V`` (measurement)
      noise intensities default to ``I_5`` and ``I_2``.

    Raises ``ValueError`` for ``s = A[1, 2] = 0`` (not observable), missing or wrong-length
    ``poles``, or an unknown ``method``.
    """
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    _check_speed(A)
    n, p = A.shape[0], C.shape[0]
    if C.shape != (p, n):
        raise ValueError(f"C must have shape (p, {n}), got {C.shape}")
    if not is_observable(A, C):
        raise ValueError("(A, C) is not observable")
    if method == "place":
        if poles is None or np.size(poles) != n:
            raise ValueError(f"method='place' needs poles with {n} values, got {poles!r}")
        return _place(A.T, C.T, np.asarray(poles), 'observer poles').T
    if method == "lqe":
        W = np.eye(n) if W is None else np.asarray(W, dtype=float)
        V = np.eye(p) if V is None else np.asarray(V, dtype=float)
        P = scipy.linalg.solve_continuous_are(A.T, C.T, W, V)
        return np.linalg.solve(V, C @ P).T
    raise ValueError(f"method = {method!r}; expected 'place' or 'lqe'")


def zoh_discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: ``Ad = e^{A dt}``, ``Bd = int_0^dt e^{A t} dt B``.

    Computed as one matrix exponential, ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``.  Use it
    to run the continuous design at the env's sampling rate (e.g. ``dt = 0.01`` or ``0.05``):
    ``x[k+1] = Ad x[k] + Bd u[k]``; for the observer pass ``A - L C`` and ``[B, L]``.  Raises
    ``ValueError`` unless ``dt > 0``.
    """
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt = {dt!r} must be a positive finite number of seconds")
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def _check_dt(dt: float) -> None:
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt = {dt!r} must be a positive finite number of seconds")


def discrete_state_feedback_gain(
    A: np.ndarray,
    B: np.ndarray,
    dt: float,
    method: str = "place",
    *,
    poles: np.ndarray | None = None,
    Q: np.ndarray | None = None,
    R: np.ndarray | None = None,
    feedforward: bool = True,
    C: np.ndarray | None = None,
) -> np.ndarray:
    """Gain ``K = [K_c, K_12]`` (``(2, 5)``) for the sampled law ``u~[k] = -K x~[k]``, held over ``dt``.

    The sampled counterpart of :func:`state_feedback_gain`, designed on the zero-order-hold
    discretisation ``(Ad_c, Bd_c) = zoh_discretize(A_c, B_c, dt)`` of the controllable block of eq. 30,
    so that the loop closed through the env's hold has exactly the designed modes at any ``dt``:

    - ``method="place"``: ``eig(Ad_c - Bd_c K_c) = exp(poles dt)``; ``poles`` (3 values) are given
      in continuous time (1/s), the z-plane images of the s-plane poles;
    - ``method="lqr"``: ``K_c = (R dt + Bd_c^T P Bd_c)^-1 Bd_c^T P Ad_c`` with ``P`` from
      ``solve_discrete_are(Ad_c, Bd_c, Q dt, R dt)`` (the sampled continuous cost; defaults
      ``Q = I_3``, ``R = I_2``).

    ``K_12 = -(K_c Pi + Gamma)`` with :func:`regulator_equations` (``feedforward=True``), or 0.
    Raises ``ValueError`` for ``s = A[1, 2] = 0``, ``dt <= 0``, a matrix not of the form (30),
    missing or wrong-length ``poles``, or an unknown ``method``.
    """
    A, B = _eq30_form(A, B)
    _check_dt(dt)
    Ad_c, Bd_c = zoh_discretize(A[:_N_C, :_N_C], B[:_N_C], dt)
    if method == "place":
        _check_pole_count(poles)
        z = np.exp(np.asarray(poles, dtype=complex).ravel() * dt)
        K_c = _place(Ad_c, Bd_c, np.real_if_close(z), 'poles (as z = exp(p dt))')
    elif method == "lqr":
        Q, R = _lqr_weights(Q, R, B.shape[-1])
        P = scipy.linalg.solve_discrete_are(Ad_c, Bd_c, Q * dt, R * dt)
        K_c = np.linalg.solve(R * dt + Bd_c.T @ P @ Bd_c, Bd_c.T @ P @ Ad_c)
    else:
        raise ValueError(f"method = {method!r}; expected 'place' or 'lqr'")
    return _with_leader_gain(K_c, A, B, C, feedforward)


def discrete_observer_gain(
    A: np.ndarray,
    C: np.ndarray,
    dt: float,
    method: str = "place",
    *,
    poles: np.ndarray | None = None,
    W: np.ndarray | None = None,
    V: np.ndarray | None = None,
) -> np.ndarray:
    """Gain ``L`` (``(5, 2)``) of the sampled predictor-corrector Luenberger observer of eq. 30::

        predict  x^-[k] = Ad x^[k-1] + Bd u~[k-1]        (the zero-order-hold model over dt)
        correct  x^[k]  = x^-[k] + L (y~[k] - C x^-[k])   (the current measurement, no delay)

    whose error obeys ``e[k] = (Ad - L C Ad) e[k-1]`` with ``Ad = e^{A dt}``.

    - ``method="place"``: ``eig(Ad - L C Ad) = exp(poles dt)`` (5 continuous-time poles, each
      repeated at most twice);
    - ``method="lqe"``: the steady-state (current-form) Kalman gain ``L = P C^T (C P C^T + V/dt)^-1``
      with ``P`` from ``solve_discrete_are(Ad^T, C^T, W dt, V / dt)`` (continuous intensities ``W``,
      ``V`` sampled at ``dt``; defaults ``I_5`` and ``I_2``).

    The predict step may use the nonlinear model instead (:func:`augmented_step`); ``L`` then sets
    the error dynamics of its linearisation.  Raises ``ValueError`` for ``s = A[1, 2] = 0`` (not
    observable), ``dt <= 0``, missing or wrong-length ``poles``, or an unknown ``method``.
    """
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    _check_speed(A)
    _check_dt(dt)
    n, p = A.shape[0], C.shape[0]
    if C.shape != (p, n):
        raise ValueError(f"C must have shape (p, {n}), got {C.shape}")
    if not is_observable(A, C):
        raise ValueError("(A, C) is not observable")
    Ad = scipy.linalg.expm(A * dt)
    if method == "place":
        if poles is None or np.size(poles) != n:
            raise ValueError(f"method='place' needs poles with {n} values, got {poles!r}")
        z = np.real_if_close(np.exp(np.asarray(poles, dtype=complex).ravel() * dt))
        return _place(Ad.T, (C @ Ad).T, z, 'observer poles (as z = exp(p dt))').T
    if method == "lqe":
        W = np.eye(n) if W is None else np.asarray(W, dtype=float)
        V = np.eye(p) if V is None else np.asarray(V, dtype=float)
        P = scipy.linalg.solve_discrete_are(Ad.T, C.T, W * dt, V / dt)
        return np.linalg.solve(C @ P @ C.T + V / dt, C @ P).T
    raise ValueError(f"method = {method!r}; expected 'place' or 'lqe'")


def sampled_closed_loop(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray, L: np.ndarray, dt: float
) -> np.ndarray:
    """The linear sampled-data loop of plant (30), hold, gain ``K`` and the observer of
    :func:`discrete_observer_gain` with gain ``L``, on the stacked state ``(x~[k], x^[k])``::

        [[Ad,        -Bd K              ],
         [L C Ad,    Ad - Bd K - L C Ad ]]        (Ad, Bd) = zoh_discretize(A, B, dt)

    Its eigenvalues are those of ``Ad - Bd K`` and ``Ad - L C Ad`` (separation principle); the
    loop is stable iff all lie inside the unit circle.  Shape ``(10, 10)``.
    """
    Ad, Bd = zoh_discretize(A, B, dt)
    K, L, C = np.asarray(K, dtype=float), np.asarray(L, dtype=float), np.asarray(C, dtype=float)
    return np.block([[Ad, -Bd @ K], [L @ C @ Ad, Ad - Bd @ K - L @ C @ Ad]])


def loop_radius(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray, L: np.ndarray, dt: float
) -> float:
    """Spectral radius of the sampled loop's own modes: ``eig(Ad_c - Bd_c K_c)`` (the regulated block
    ``(x1, x2, x3)``) and ``eig(Ad - L C Ad)`` (the observer error).

    By the separation principle these and the leader block's ``eig(e^{A_22 dt})`` are the eigenvalues
    of :func:`sampled_closed_loop`; the leader block is exogenous (at ``e^{-dt}`` for the decaying
    model, exactly 1 for the random walk, whatever the gains), so the loop is stable iff this radius
    is < 1.
    """
    _check_dt(dt)
    A, B = _eq30_form(A, B)
    K, L, C = np.asarray(K, dtype=float), np.asarray(L, dtype=float), np.asarray(C, dtype=float)
    Ad_c, Bd_c = zoh_discretize(A[:_N_C, :_N_C], B[:_N_C], dt)
    Ad = scipy.linalg.expm(A * dt)
    regulated = np.linalg.eigvals(Ad_c - Bd_c @ K[:, :_N_C])
    observer = np.linalg.eigvals(Ad - L @ C @ Ad)
    return float(np.max(np.abs(np.r_[regulated, observer])))


def augmented_step(
    xa: np.ndarray, u: np.ndarray, s: float, delta: float, dt: float, substeps: int = 4,
    leader_model: str = "decaying",
) -> np.ndarray:
    """``xa`` after holding ``u`` for ``dt`` on the nonlinear model :func:`augmented_dynamics`.

    Classical fourth-order Runge-Kutta with ``substeps`` equal steps (local error
    ``O((dt / substeps)^5)``); the prediction step of a nonlinear-model observer.  While the
    leader model rests at ``(x4, x5) = (s, 0)`` this is the exact relative motion of two unicycles
    to within the integration error (with ``leader_model="random_walk"`` while ``(x4, x5)`` are the
    leader's constant velocities).  ``xa`` is ``(..., 5)``, ``u`` ``(..., 2)``; returns ``(..., 5)``.
    Raises ``ValueError`` unless ``dt > 0`` and ``substeps >= 1``.  Each step is
    :func:`augmented_rk4` (the baselines call that directly, on inputs they have checked).
    """
    _check_dt(dt)
    _check_leader_model(leader_model)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps = {substeps!r} must be an integer >= 1")
    x = np.asarray(xa, dtype=float)
    u = np.asarray(u, dtype=float)
    h = dt / int(substeps)
    for _ in range(int(substeps)):
        x = augmented_rk4(x, u, s, delta, h, leader_model)
    return x


def augmented_rk4(
    xa: np.ndarray, u: np.ndarray, s: float, delta: float, h: float, leader_model: str
) -> np.ndarray:
    """One classical RK4 step of length ``h`` on :func:`augmented_dynamics`, unchecked: the hot path.

    The implementation behind :func:`augmented_step` (which checks its arguments and calls this
    ``substeps`` times), for callers that have validated their inputs once: ``xa`` float
    ``(..., 5)``, ``u`` float ``(..., 2)`` (broadcasting), ``h > 0``, ``leader_model`` one of
    :data:`LEADER_MODELS` (anything but ``"decaying"`` is taken as ``"random_walk"``).  Returns a
    new ``(..., 5)`` array.

    The stages are written on columns: ``x1' = (-v_f + x2 w_f) + cos(x3) v_l``,
    ``x2' = -(x1 + delta) w_f + sin(x3) v_l``, ``x3' = -w_f + w_l`` (the two products of
    :func:`~vfl_env.sim.kinematics.relative_dynamics`'s ``f(x) u + g(x) d``, whose other terms are
    exact zeros), and ``v_l' = -(v_l - s)``, ``w_l' = -w_l`` (``"decaying"``) or 0
    (``"random_walk"``, where ``v_l``, ``w_l`` are carried over unchanged).  The vectorised
    :func:`augmented_dynamics` is its test oracle (``tests/sim/test_sampled_design.py``: the RK4 of
    it agrees bit for bit on finite inputs, up to the sign of a zero).
    """
    decaying = leader_model == "decaying"
    nv, w = -u[..., 0], u[..., 1]
    nw = -w
    half, sixth = 0.5 * h, h / 6.0

    def rates(y1, y2, y3, yv, yw):
        k = [(nv + y2 * w) + np.cos(y3) * yv, -(y1 + delta) * w + np.sin(y3) * yv, nw + yw]
        if decaying:
            k += [-(yv - s), -yw]
        return k

    def stage(k, c):
        cols = [xa[..., i] + c * k[i] for i in range(len(k))]
        return cols if decaying else cols + [xa[..., 3], xa[..., 4]]

    k1 = rates(*(xa[..., i] for i in range(5)))
    k2 = rates(*stage(k1, half))
    k3 = rates(*stage(k2, half))
    k4 = rates(*stage(k3, h))
    out = np.empty(np.broadcast_shapes(np.shape(xa), np.shape(u)[:-1] + (5,)))
    for i in range(len(k1)):
        out[..., i] = xa[..., i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    if not decaying:
        out[..., 3:5] = xa[..., 3:5]
    return out
