"""Known-answer tests for the sampled (zero-order-hold) design helpers of ``linearization``."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from vfl_env.sim.kinematics import follower_pose_from_relative, relative_state, unicycle_step
from vfl_env.sim.linearization import (
    augmented_dynamics,
    augmented_rk4,
    augmented_step,
    discrete_observer_gain,
    discrete_state_feedback_gain,
    linearize,
    regulator_equations,
    sampled_closed_loop,
    state_feedback_gain,
    zoh_discretize,
)

SLOTS = [(1.5, 1.0), (1.0, 0.0), (0.8, -0.6)]
DELTAS = [0.0, 0.2, -0.3]
DTS = [0.01, 0.05]
K_POLES = np.array([-1.0, -1.5, -2.0])
L_POLES = np.array([-3.0, -3.5, -4.0, -4.5, -5.0])


def _sorted(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("slot", SLOTS)
def test_regulator_equations_known_answer(slot, delta):
    s = 0.8
    A, B, _ = linearize(np.array(slot), s, delta)
    Pi, Gamma = regulator_equations(A, B)
    expected_pi = np.zeros((3, 2))
    expected_pi[2, 1] = (slot[0] + delta) / s
    np.testing.assert_allclose(Pi, expected_pi, atol=1e-12)
    np.testing.assert_allclose(Gamma, [[1.0, slot[1]], [0.0, 1.0]], atol=1e-12)
    # the rest point is a continuous equilibrium for constant w
    np.testing.assert_allclose(A[:3, :3] @ Pi + A[:3, 3:] + B[:3] @ Gamma, 0.0, atol=1e-12)


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("slot", SLOTS)
def test_discrete_state_feedback_places_exp_poles(slot, delta, dt):
    A, B, _ = linearize(np.array(slot), 1.0, delta)
    K = discrete_state_feedback_gain(A, B, dt, "place", poles=K_POLES)
    Ad_c, Bd_c = zoh_discretize(A[:3, :3], B[:3], dt)
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(Ad_c - Bd_c @ K[:, :3])),
                               _sorted(np.exp(K_POLES * dt)), atol=1e-9)
    Pi, Gamma = regulator_equations(A, B)
    np.testing.assert_allclose(K[:, 3:], -(K[:, :3] @ Pi + Gamma), atol=1e-9)
    np.testing.assert_array_equal(
        discrete_state_feedback_gain(A, B, dt, "place", poles=K_POLES, feedforward=False)[:, 3:], 0.0)


def test_discrete_gain_tends_to_the_continuous_one():
    A, B, _ = linearize(np.array([1.5, 1.0]), 1.0, 0.2)
    Kc = state_feedback_gain(A, B, "place", poles=K_POLES)
    Kd = discrete_state_feedback_gain(A, B, 1e-5, "place", poles=K_POLES)
    np.testing.assert_allclose(Kd, Kc, rtol=1e-3, atol=1e-3)
    Kc = state_feedback_gain(A, B, "lqr")
    Kd = discrete_state_feedback_gain(A, B, 1e-4, "lqr")
    np.testing.assert_allclose(Kd, Kc, rtol=1e-2, atol=1e-3)


@pytest.mark.parametrize("dt", DTS)
def test_discrete_lqr_solves_the_riccati_equation(dt):
    A, B, _ = linearize(np.array([1.2, 0.5]), 1.0, 0.2)
    Q, R = np.diag([2.0, 1.0, 0.5]), np.diag([1.0, 3.0])
    K = discrete_state_feedback_gain(A, B, dt, "lqr", Q=Q, R=R)
    Ad, Bd = zoh_discretize(A[:3, :3], B[:3], dt)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q * dt, R * dt)
    np.testing.assert_allclose(K[:, :3], np.linalg.solve(R * dt + Bd.T @ P @ Bd, Bd.T @ P @ Ad))
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K[:, :3]))) < 1.0


@pytest.mark.parametrize("dt", DTS)
@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("slot", SLOTS)
def test_discrete_observer_places_exp_poles(slot, delta, dt):
    A, _, C = linearize(np.array(slot), 1.0, delta)
    L = discrete_observer_gain(A, C, dt, "place", poles=L_POLES)
    Ad = scipy.linalg.expm(A * dt)
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(Ad - L @ C @ Ad)),
                               _sorted(np.exp(L_POLES * dt)), atol=1e-9)


@pytest.mark.parametrize("dt", DTS)
def test_discrete_lqe_is_the_current_kalman_gain(dt):
    A, _, C = linearize(np.array([1.5, 1.0]), 1.0, 0.2)
    W, V = np.diag([0.1, 0.1, 0.2, 0.5, 0.5]), np.diag([0.01, 0.02])
    L = discrete_observer_gain(A, C, dt, "lqe", W=W, V=V)
    Ad = scipy.linalg.expm(A * dt)
    # the a-priori covariance solves P = Ad (P - P C^T (C P C^T + Vd)^-1 C P) Ad^T + Wd
    P = scipy.linalg.solve_discrete_are(Ad.T, C.T, W * dt, V / dt)
    post = P - P @ C.T @ np.linalg.solve(C @ P @ C.T + V / dt, C @ P)
    np.testing.assert_allclose(Ad @ post @ Ad.T + W * dt, P, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(L, P @ C.T @ np.linalg.inv(C @ P @ C.T + V / dt), rtol=1e-8)
    assert np.max(np.abs(np.linalg.eigvals(Ad - L @ C @ Ad))) < 1.0


@pytest.mark.parametrize("dt", DTS)
def test_sampled_closed_loop_separation_principle(dt):
    A, B, C = linearize(np.array([1.5, 1.0]), 1.0, 0.2)
    K = discrete_state_feedback_gain(A, B, dt, "place", poles=K_POLES)
    L = discrete_observer_gain(A, C, dt, "place", poles=L_POLES)
    M = sampled_closed_loop(A, B, C, K, L, dt)
    assert M.shape == (10, 10)
    Ad, Bd = zoh_discretize(A, B, dt)
    expected = np.concatenate([np.linalg.eigvals(Ad - Bd @ K), np.linalg.eigvals(Ad - L @ C @ Ad)])
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(M)), _sorted(expected), atol=1e-6)
    # the leader modes at -1 are the slowest ones
    assert np.max(np.abs(np.linalg.eigvals(M))) == pytest.approx(np.exp(-dt), abs=1e-9)


@pytest.mark.parametrize("delta", [0.2, -0.3])
def test_augmented_step_is_the_exact_relative_motion_at_rest(delta):
    """With the leader model at rest (x4 = s, x5 = 0), two exact unicycle arcs give the answer."""
    dt, s = 0.05, 1.0
    rel = np.array([1.4, 0.9, 0.3])
    u = np.array([1.3, -0.7])
    leader = np.array([0.3, -0.2, 0.4])
    follower = follower_pose_from_relative(leader, rel, delta)
    truth = relative_state(unicycle_step(leader, s, 0.0, dt), unicycle_step(follower, u[0], u[1], dt),
                           delta)
    got = augmented_step(np.r_[rel, s, 0.0], u, s, delta, dt)
    np.testing.assert_allclose(got[:3], truth, atol=1e-9)
    np.testing.assert_allclose(got[3:], [s, 0.0], atol=1e-15)


def test_augmented_step_matches_an_ode_solver_off_rest():
    s, delta, dt = 1.0, 0.2, 0.05
    xa = np.array([1.4, 0.9, 0.3, 0.6, 0.4])
    u = np.array([1.3, -0.7])
    ref = scipy.integrate.solve_ivp(lambda t, x: augmented_dynamics(x, u, s, delta), (0, dt), xa,
                                    rtol=1e-12, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(augmented_step(xa, u, s, delta, dt), ref, atol=1e-9)
    # batched rows are independent
    batch = augmented_step(np.stack([xa, xa * 0.5]), np.stack([u, -u]), s, delta, dt)
    np.testing.assert_allclose(batch[0], augmented_step(xa, u, s, delta, dt))
    np.testing.assert_allclose(batch[1], augmented_step(xa * 0.5, -u, s, delta, dt))


def _oracle_step(xa, u, s, delta, dt, substeps, leader_model):
    """``augmented_step`` as the RK4 of the vectorised ``augmented_dynamics`` (the oracle)."""
    x = np.asarray(xa, dtype=float)
    h = dt / substeps
    for _ in range(substeps):
        k1 = augmented_dynamics(x, u, s, delta, leader_model)
        k2 = augmented_dynamics(x + 0.5 * h * k1, u, s, delta, leader_model)
        k3 = augmented_dynamics(x + 0.5 * h * k2, u, s, delta, leader_model)
        k4 = augmented_dynamics(x + h * k3, u, s, delta, leader_model)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@pytest.mark.parametrize("leader_model", ["random_walk", "decaying"])
def test_augmented_step_is_the_rk4_of_augmented_dynamics_bit_for_bit(leader_model):
    # augmented_rk4 (the unchecked column form the baselines call) is augmented_step's implementation
    rng = np.random.default_rng(7)
    for rows in (1, 5, 64, 1000):
        xa = rng.normal(size=(rows, 5)) * [2.0, 2.0, 1.5, 1.0, 1.0]
        u = rng.normal(size=(rows, 2)) * 2.0
        for dt, s, delta in ((0.01, 1.0, 0.2), (0.05, 0.3, 0.0), (0.0625, 2.0, -0.2), (0.1, 1.0, 0.2)):
            for substeps in (1, 3):
                expected = _oracle_step(xa, u, s, delta, dt, substeps, leader_model)
                got = augmented_step(xa, u, s, delta, dt, substeps, leader_model)
                np.testing.assert_array_equal(got, expected)
                assert got.shape == (rows, 5)
            np.testing.assert_array_equal(augmented_rk4(xa, u, s, delta, dt, leader_model),
                                          _oracle_step(xa, u, s, delta, dt, 1, leader_model))
    # leading axes broadcast as in augmented_dynamics: one input for many states, one state alone
    xa, u = rng.normal(size=(2, 3, 5)), rng.normal(size=2)
    np.testing.assert_array_equal(augmented_step(xa, u, 1.0, 0.2, 0.05, 2, leader_model),
                                  _oracle_step(xa, u, 1.0, 0.2, 0.05, 2, leader_model))
    np.testing.assert_array_equal(augmented_step(xa[0, 0], rng.normal(size=(4, 2)), 1.0, 0.2, 0.05, 1,
                                                 leader_model).shape, (4, 5))
    assert augmented_step(list(xa[0, 0]), [0.5, 0.1], 1.0, 0.2, 0.05).shape == (5,)


def test_sampled_helpers_refuse_bad_arguments():
    A, B, C = linearize(np.array([1.5, 1.0]), 1.0, 0.2)
    A0, B0, C0 = linearize(np.array([1.5, 1.0]), 0.0, 0.2)
    with pytest.raises(ValueError, match="s = "):
        discrete_state_feedback_gain(A0, B0, 0.01, poles=K_POLES)
    with pytest.raises(ValueError, match="s = "):
        discrete_observer_gain(A0, C0, 0.01, poles=L_POLES)
    with pytest.raises(ValueError, match="s = "):
        regulator_equations(A0, B0)
    with pytest.raises(ValueError, match="dt"):
        discrete_state_feedback_gain(A, B, 0.0, poles=K_POLES)
    with pytest.raises(ValueError, match="dt"):
        discrete_observer_gain(A, C, -1.0, poles=L_POLES)
    with pytest.raises(ValueError, match="poles"):
        discrete_state_feedback_gain(A, B, 0.01, poles=[-1.0])
    with pytest.raises(ValueError, match="poles"):
        discrete_observer_gain(A, C, 0.01, poles=K_POLES)
    with pytest.raises(ValueError, match="method"):
        discrete_state_feedback_gain(A, B, 0.01, "magic")
    with pytest.raises(ValueError, match="method"):
        discrete_observer_gain(A, C, 0.01, "kalman")
    with pytest.raises(ValueError, match="dt"):
        augmented_step(np.zeros(5), np.zeros(2), 1.0, 0.2, 0.0)
    with pytest.raises(ValueError, match="substeps"):
        augmented_step(np.zeros(5), np.zeros(2), 1.0, 0.2, 0.01, substeps=0)


def _mismatched_loop(A, B_true, B_design, C, K, L, dt):
    """Plant (A, B_true) under gain K and an observer whose model uses B_design (test-only)."""
    Ad, Bd = zoh_discretize(A, B_true, dt)
    _, Bm = zoh_discretize(A, B_design, dt)
    LC = L @ C
    return np.block([[Ad, -Bd @ K],
                     [LC @ Ad, Ad - LC @ Ad - (np.eye(5) - LC) @ Bm @ K - LC @ Bd @ K]])


@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_a_design_on_the_printed_B_is_slow_but_stable_with_the_default_poles(dt):
    """ERRATA warns that a design on the printed (wrong-sign) B has a lightly damped mode that a
    100 Hz hold destabilises.  With the baseline's default poles it leaves a slow, stable mode
    (about -0.25 1/s) at 100 Hz and 20 Hz: the warning depends on the design.  Recorded here."""
    A, B, C = linearize(np.array([1.5, 1.0]), 1.0, 0.0)
    B_printed = B.copy()
    B_printed[:2, 1] *= -1.0  # [[-1, -x2], [0, x1]]
    K = discrete_state_feedback_gain(A, B_printed, dt, "place", poles=(-1.0, -1.5, -2.0))
    L = discrete_observer_gain(A, C, dt, "place", poles=(-3.0, -3.5, -4.0, -4.5, -5.0))
    radius = np.abs(np.linalg.eigvals(_mismatched_loop(A, B, B_printed, C, K, L, dt))).max()
    rate = np.log(radius) / dt
    assert radius < 1.0 and -0.3 < rate < -0.2
    K_true = discrete_state_feedback_gain(A, B, dt, "place", poles=(-1.0, -1.5, -2.0))
    matched = np.abs(np.linalg.eigvals(_mismatched_loop(A, B, B, C, K_true, L, dt))).max()
    assert np.isclose(np.log(matched) / dt, -1.0, atol=1e-6)  # the slowest designed mode
