"""Known-answer tests for the linearised follow-the-leader model and its linear design (IV-B)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from vfl_env.sim.kinematics import relative_dynamics
from vfl_env.sim.linearization import (
    augmented_dynamics,
    equilibrium,
    is_observable,
    is_stabilizable,
    linearize,
    observer_gain,
    state_feedback_gain,
    zoh_discretize,
)

SLOTS = [(1.0, 0.0), (1.2, 0.5), (0.8, -0.6), (-0.2, 1.0)]
SPEEDS = [1.0, 0.4, -0.7]
DELTAS = [0.0, 0.2]
K_POLES = [-1.5, -2.0, -2.5]
L_POLES = [-3.0, -3.5, -4.0, -4.5, -5.0]


def _numerical_jacobians(xa, u, s, delta, eps=1e-6):
    def f(x, v):
        return augmented_dynamics(x, v, s, delta)

    A = np.stack([(f(xa + e, u) - f(xa - e, u)) / (2 * eps) for e in np.eye(5) * eps], axis=-1)
    B = np.stack([(f(xa, u + e) - f(xa, u - e)) / (2 * eps) for e in np.eye(2) * eps], axis=-1)
    return A, B


@pytest.mark.parametrize("delta", DELTAS + [-0.3])
@pytest.mark.parametrize("s", SPEEDS)
@pytest.mark.parametrize("slot", SLOTS)
def test_equilibrium_is_an_equilibrium(slot, s, delta):
    xa, u = equilibrium(np.array(slot), s, delta)
    np.testing.assert_array_equal(xa, [slot[0], slot[1], 0.0, s, 0.0])
    np.testing.assert_array_equal(u, [s, 0.0])  # u* = (s, 0) for every delta
    np.testing.assert_allclose(augmented_dynamics(xa, u, s, delta), 0.0, atol=1e-15)


@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("s", SPEEDS)
@pytest.mark.parametrize("slot", SLOTS)
def test_linearize_equals_numerical_jacobian(slot, s, delta):
    A, B, C = linearize(np.array(slot), s, delta)
    xa, u = equilibrium(np.array(slot), s, delta)
    A_num, B_num = _numerical_jacobians(xa, u, s, delta)
    np.testing.assert_allclose(A, A_num, atol=1e-8)
    np.testing.assert_allclose(B, B_num, atol=1e-8)
    np.testing.assert_array_equal(C, np.hstack([np.eye(2), np.zeros((2, 3))]))


@pytest.mark.parametrize("slot", SLOTS)
def test_delta_zero_matches_errata(slot):
    s = 0.8
    x1, x2 = slot
    A, B, _ = linearize(np.array(slot), s, 0.0)
    A_errata = np.array(
        [[0, 0, 0, 1, 0], [0, 0, s, 0, 0], [0, 0, 0, 0, 1], [0, 0, 0, -1, 0], [0, 0, 0, 0, -1]],
        dtype=float,
    )
    B_errata = np.array([[-1, x2], [0, -x1], [0, -1], [0, 0], [0, 0]], dtype=float)
    np.testing.assert_array_equal(A, A_errata)
    np.testing.assert_array_equal(B, B_errata)
    # delta only moves B[1, 1]
    A_d, B_d, _ = linearize(np.array(slot), s, 0.3)
    np.testing.assert_array_equal(A_d, A)
    assert B_d[1, 1] - B[1, 1] == pytest.approx(-0.3)
    assert np.count_nonzero(B_d - B) == 1


def test_linearize_batched():
    slots = np.array(SLOTS)
    A, B, C = linearize(slots, np.array([1.0, 0.5, 0.0, -1.0]), 0.2)
    assert A.shape == (4, 5, 5) and B.shape == (4, 5, 2) and C.shape == (4, 2, 5)
    for i, slot in enumerate(SLOTS):
        Ai, Bi, _ = linearize(np.array(slot), [1.0, 0.5, 0.0, -1.0][i], 0.2)
        np.testing.assert_array_equal(A[i], Ai)
        np.testing.assert_array_equal(B[i], Bi)


@pytest.mark.parametrize("delta", DELTAS + [-0.5])
@pytest.mark.parametrize("slot", SLOTS + [(-0.2, 0.4)])  # includes x1* = -delta for delta = 0.2
def test_stabilizable_and_observable_iff_s_nonzero(slot, delta):
    for s in (1.0, -0.5, 1e-3):
        A, B, C = linearize(np.array(slot), s, delta)
        assert is_stabilizable(A, B)
        assert is_observable(A, C)
    A, B, C = linearize(np.array(slot), 0.0, delta)
    assert not is_stabilizable(A, B)
    assert not is_observable(A, C)


def test_pbh_known_answers():
    A = np.diag([1.0, -2.0])
    assert is_stabilizable(A, np.array([[1.0], [0.0]]))  # the uncontrollable mode is stable
    assert not is_stabilizable(A, np.array([[0.0], [1.0]]))
    assert is_observable(A, np.array([[1.0, 1.0]]))
    assert not is_observable(A, np.array([[1.0, 0.0]]))


def _same_spectrum(actual, desired):
    """Compare eigenvalue sets through their characteristic polynomials (order-free)."""
    np.testing.assert_allclose(np.poly(actual), np.poly(desired), atol=1e-6)


@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("s", SPEEDS)
@pytest.mark.parametrize("slot", SLOTS)
def test_placed_poles(slot, s, delta):
    A, B, C = linearize(np.array(slot), s, delta)
    for feedforward in (True, False):
        K = state_feedback_gain(A, B, "place", poles=K_POLES, feedforward=feedforward)
        assert K.shape == (2, 5)
        _same_spectrum(np.linalg.eigvals(A - B @ K), K_POLES + [-1.0, -1.0])
    L = observer_gain(A, C, "place", poles=L_POLES)
    assert L.shape == (5, 2)
    _same_spectrum(np.linalg.eigvals(A - L @ C), L_POLES)
    complex_poles = [-1.0 + 1.0j, -1.0 - 1.0j, -2.0]
    K = state_feedback_gain(A, B, "place", poles=complex_poles)
    _same_spectrum(np.linalg.eigvals(A - B @ K), complex_poles + [-1.0, -1.0])


@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("slot", SLOTS)
def test_lqr_and_lqe(slot, delta):
    A, B, C = linearize(np.array(slot), 1.0, delta)
    Q, R = np.diag([2.0, 1.0, 0.5]), np.diag([1.0, 3.0])
    K = state_feedback_gain(A, B, "lqr", Q=Q, R=R)
    A_c, B_c = A[:3, :3], B[:3]
    P = scipy.linalg.solve_continuous_are(A_c, B_c, Q, R)
    np.testing.assert_allclose(K[:, :3], np.linalg.solve(R, B_c.T @ P))
    # the Riccati equation holds and the loop is stable
    Acl = A_c - B_c @ K[:, :3]
    np.testing.assert_allclose(Acl.T @ P + P @ Acl + Q + K[:, :3].T @ R @ K[:, :3], 0.0, atol=1e-9)
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)
    L = observer_gain(A, C, "lqe", W=np.eye(5) * 0.1, V=np.eye(2) * 0.01)
    assert np.all(np.linalg.eigvals(A - L @ C).real < 0)


@pytest.mark.parametrize("delta", DELTAS)
@pytest.mark.parametrize("s", SPEEDS)
@pytest.mark.parametrize("slot", SLOTS)
def test_feedforward_zeroes_steady_state_formation_error(slot, s, delta):
    A, B, _ = linearize(np.array(slot), s, delta)
    K = state_feedback_gain(A, B, "place", poles=K_POLES)
    Acl = A - B @ K
    # steady state of (x1, x2, x3) for constant leader-velocity deviations w = (dv_l, w_l)
    ss = -np.linalg.solve(Acl[:3, :3], Acl[:3, 3:])
    np.testing.assert_allclose(ss[:2], 0.0, atol=1e-9)
    np.testing.assert_allclose(ss[2], [0.0, (slot[0] + delta) / s], atol=1e-9)
    # the feed-forward part is Gamma w: v_f = v_l + x2* w_l, w_f = w_l
    K0 = state_feedback_gain(A, B, "place", poles=K_POLES, feedforward=False)
    np.testing.assert_array_equal(K0[:, 3:], 0.0)
    Pi = np.zeros((3, 2))
    Pi[2, 1] = (slot[0] + delta) / s
    np.testing.assert_allclose(-(K[:, 3:] + K[:, :3] @ Pi), [[1.0, slot[1]], [0.0, 1.0]], atol=1e-9)


@pytest.mark.parametrize("delta", DELTAS)
def test_observer_controller_converges_on_the_nonlinear_model(delta):
    """End to end: a moving leader, y = (x1, x2) only, RK4 on the corrected eq. 19."""
    slot, s, dt = np.array([1.0, 0.3]), 1.0, 0.01
    A, B, C = linearize(slot, s, delta)
    K = state_feedback_gain(A, B, "place", poles=K_POLES)
    L = observer_gain(A, C, "place", poles=L_POLES)
    xa_star, u_star = equilibrium(slot, s, delta)
    x = np.array([1.3, 0.1, 0.2])  # true relative state, off the slot
    est = np.zeros(5)  # estimate of the deviation xa - xa*
    d = np.array([s, 0.0])
    for _ in range(2000):
        u_dev = -K @ est
        u = u_star + u_dev
        k1 = relative_dynamics(x, u, d, delta)
        k2 = relative_dynamics(x + dt / 2 * k1, u, d, delta)
        k3 = relative_dynamics(x + dt / 2 * k2, u, d, delta)
        k4 = relative_dynamics(x + dt * k3, u, d, delta)
        y_dev = x[:2] - slot
        est = est + dt * (A @ est + B @ u_dev + L @ (y_dev - C @ est))
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, [slot[0], slot[1], 0.0], atol=1e-4)
    np.testing.assert_allclose(est, 0.0, atol=1e-4)


def test_s_zero_is_refused():
    A, B, C = linearize(np.array([1.0, 0.0]), 0.0, 0.2)
    with pytest.raises(ValueError, match=r"s = A\[1, 2\] = 0.0.*nonzero.*stabilisable"):
        state_feedback_gain(A, B, "place", poles=K_POLES)
    with pytest.raises(ValueError, match=r"s = A\[1, 2\] = 0.0.*observable"):
        observer_gain(A, C, "place", poles=L_POLES)
    with pytest.raises(ValueError, match="s = "):
        state_feedback_gain(A, B, "lqr")
    with pytest.raises(ValueError, match="s = "):
        observer_gain(A, C, "lqe")


def test_bad_arguments_raise():
    A, B, C = linearize(np.array([1.0, 0.0]), 1.0, 0.2)
    with pytest.raises(ValueError, match="poles"):
        state_feedback_gain(A, B, "place")
    with pytest.raises(ValueError, match="poles"):
        state_feedback_gain(A, B, "place", poles=[-1.0, -2.0])
    with pytest.raises(ValueError, match="method"):
        state_feedback_gain(A, B, "magic")
    with pytest.raises(ValueError, match="poles"):
        observer_gain(A, C, "place", poles=K_POLES)
    with pytest.raises(ValueError, match="method"):
        observer_gain(A, C, "kalman")
    A_bad = A.copy()
    A_bad[3, 0] = 1.0
    with pytest.raises(ValueError, match="form of eq. 30"):
        state_feedback_gain(A_bad, B, "place", poles=K_POLES)
    with pytest.raises(ValueError, match="dt"):
        zoh_discretize(A, B, 0.0)


@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_zoh_discretize(dt):
    A, B, C = linearize(np.array([1.2, 0.5]), 1.0, 0.2)
    Ad, Bd = zoh_discretize(A, B, dt)
    Ad_ref, Bd_ref, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((2, 2))), dt, method="zoh")
    np.testing.assert_allclose(Ad, Ad_ref, atol=1e-12)
    np.testing.assert_allclose(Bd, Bd_ref, atol=1e-12)
    # the sampled closed loop of the continuous design stays stable at 100 Hz and 20 Hz
    K = state_feedback_gain(A, B, "place", poles=K_POLES)
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))) < 1.0
