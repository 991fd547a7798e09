"""Known-answer tests for the ERRATA separation-bearing output and its decoupling matrices."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vfl_env.sim.kinematics import relative_dynamics, wrap_angle
from vfl_env.sim.separation_bearing import (
    check_separation,
    decoupling_matrices,
    internal_dynamics,
    linearizing_input,
    linearizing_input_unchecked,
    separation_bearing,
    separation_bearing_inverse,
)

DELTAS = (0.2, -0.3, 0.05, 1.0)


def _states(n: int = 200, seed: int = 0) -> np.ndarray:
    """Random relative states with r in [0.3, 3], any direction, any heading."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.3, 3.0, n)
    ang = rng.uniform(-np.pi, np.pi, n)
    return np.stack([r * np.cos(ang), r * np.sin(ang), rng.uniform(-np.pi, np.pi, n)], axis=-1)


def _ddt(h, x, u, d, delta, eps=1e-6):
    """d/dt h(x(t)) along the corrected eq. 19, by central differences (angles wrapped)."""
    xdot = relative_dynamics(x, u, d, delta)
    diff = h(x + eps * xdot) - h(x - eps * xdot)
    diff[..., 1:] = wrap_angle(diff[..., 1:])
    return diff / (2 * eps)


def _numerical_dh(h, x, delta):
    """Columns of D_x h f(x) (u = e_j, d = 0) and D_x h g(x) (u = 0, d = e_j), (..., 3, 2)."""
    e = np.eye(2)
    zero = np.zeros(2)
    Dhf = np.stack([_ddt(h, x, e[j], zero, delta) for j in range(2)], axis=-1)
    Dhg = np.stack([_ddt(h, x, zero, e[j], delta) for j in range(2)], axis=-1)
    return Dhf, Dhg


def _printed_h(x):
    """The paper's printed output, bearing x3 + atan2(x2, x1) (only to document the erratum)."""
    y = separation_bearing(x)
    y[..., 1] = wrap_angle(x[..., 2] + np.arctan2(x[..., 1], x[..., 0]))
    return y


def test_known_values():
    y = separation_bearing(np.array([3.0, 4.0, 0.5]))
    np.testing.assert_allclose(y, [5.0, np.arctan2(4.0, 3.0) - 0.5, 0.5])
    # leader straight ahead, same heading: bearing 0
    np.testing.assert_allclose(separation_bearing([2.0, 0.0, 0.0]), [2.0, 0.0, 0.0])
    # leader to the left (x2 > 0) and turned by x3 = pi/2: psi = pi/2 - pi/2 = 0
    np.testing.assert_allclose(separation_bearing([0.0, 1.0, np.pi / 2]), [1.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(
        separation_bearing_inverse([2.0, 0.25, 0.5]), [2 * np.cos(0.75), 2 * np.sin(0.75), 0.5]
    )


def test_inverse_round_trip_batched():
    x = _states().reshape(10, 20, 3)
    y = separation_bearing(x)
    assert y.shape == x.shape
    assert np.all((y[..., 1] >= -np.pi) & (y[..., 1] < np.pi))
    np.testing.assert_allclose(separation_bearing_inverse(y), x, atol=1e-12)
    y2 = separation_bearing(separation_bearing_inverse(y))
    np.testing.assert_allclose(y2[..., 0], y[..., 0], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(y2[..., 1:] - y[..., 1:]), 0.0, atol=1e-12)


@given(
    st.floats(0.01, 100.0),
    st.floats(-np.pi, np.pi),
    st.floats(-10.0, 10.0),
)
def test_inverse_round_trip_property(r, ang, x3):
    x = np.array([r * np.cos(ang), r * np.sin(ang), x3])
    np.testing.assert_allclose(
        separation_bearing_inverse(separation_bearing(x)), x, atol=1e-12 * max(1.0, r)
    )


@pytest.mark.parametrize("delta", DELTAS)
def test_decoupling_matrices_equal_numerical_jacobians(delta):
    x = _states(100, seed=1)
    F, G = decoupling_matrices(x, delta)
    assert F.shape == G.shape == (100, 2, 2)
    Dhf, Dhg = _numerical_dh(separation_bearing, x, delta)
    np.testing.assert_allclose(F, Dhf[..., :2, :], atol=1e-6)
    np.testing.assert_allclose(G, Dhg[..., :2, :], atol=1e-6)
    # third rows: y3' = x3' = -w_f + w_l
    np.testing.assert_allclose(Dhf[..., 2, :], np.broadcast_to([0.0, -1.0], (100, 2)), atol=1e-6)
    np.testing.assert_allclose(Dhg[..., 2, :], np.broadcast_to([0.0, 1.0], (100, 2)), atol=1e-6)


@pytest.mark.parametrize("delta", DELTAS)
def test_det_F_is_delta_over_r(delta):
    x = _states(100, seed=2)
    F, _ = decoupling_matrices(x, delta)
    r = np.hypot(x[:, 0], x[:, 1])
    np.testing.assert_allclose(np.linalg.det(F), delta / r, rtol=1e-12)


@pytest.mark.parametrize("delta", DELTAS)
def test_printed_bearing_is_singular_at_x1_minus_delta_half(delta):
    """ERRATA: with the printed bearing x3 + atan2(x2, x1), det F = (delta + 2 x1) / r."""
    x = _states(100, seed=3)
    Dhf, _ = _numerical_dh(_printed_h, x, delta)
    r = np.hypot(x[:, 0], x[:, 1])
    np.testing.assert_allclose(np.linalg.det(Dhf[..., :2, :]), (delta + 2 * x[:, 0]) / r, atol=1e-6)
    # on the line x1 = -delta/2 the printed output cannot be linearised ...
    xs = np.array([[-delta / 2, 1.0, 0.3], [-delta / 2, -0.7, -2.0]])
    Dhf, _ = _numerical_dh(_printed_h, xs, delta)
    np.testing.assert_allclose(np.linalg.det(Dhf[..., :2, :]), 0.0, atol=1e-6)
    # ... while the ERRATA output is regular there
    F, _ = decoupling_matrices(xs, delta)
    np.testing.assert_allclose(np.linalg.det(F), delta / np.hypot(xs[:, 0], xs[:, 1]))


@pytest.mark.parametrize("delta", DELTAS)
def test_linearizing_input_gives_integrator_output(delta):
    rng = np.random.default_rng(4)
    x = _states(50, seed=4)
    u_tilde = rng.normal(size=(50, 2))
    d = rng.normal(size=(50, 2))
    F, G = decoupling_matrices(x, delta)
    u = linearizing_input(x, u_tilde, d, delta)
    np.testing.assert_allclose(
        np.einsum("...ij,...j->...i", F, u),
        u_tilde - np.einsum("...ij,...j->...i", G, d),
        atol=1e-12,
    )
    np.testing.assert_allclose(
        linearizing_input(x, u_tilde, None, delta),
        np.einsum("...ij,...j->...i", np.linalg.inv(F), u_tilde),
        atol=1e-10,
    )
    # closed loop along the real kinematics: (r, psi)' = u~ (eq. 22)
    xdot = relative_dynamics(x, u, d, delta)
    eps = 1e-6
    dy = separation_bearing(x + eps * xdot) - separation_bearing(x - eps * xdot)
    np.testing.assert_allclose(wrap_angle(dy[:, :2]) / (2 * eps), u_tilde, atol=1e-6)


def _linearizing_input_oracle(x, u_tilde, d, delta):
    """``F^-1 (u~ - G d)`` with ``G`` from ``decoupling_matrices`` and a batched matrix product."""
    w = u_tilde if d is None else u_tilde - np.einsum("...ij,...j->...i", decoupling_matrices(x, delta)[1], d)
    r = np.hypot(x[..., 0], x[..., 1])
    v_f = -x[..., 0] / r * w[..., 0] + x[..., 1] * w[..., 1]
    w_f = -x[..., 1] / (delta * r) * w[..., 0] - x[..., 0] / delta * w[..., 1]
    return np.stack([v_f, w_f], axis=-1)


@pytest.mark.parametrize("delta", DELTAS)
def test_linearizing_input_unchecked_is_the_checked_form_bit_for_bit(delta):
    rng = np.random.default_rng(6)
    x = _states(300, seed=6)
    u_tilde = rng.normal(size=(300, 2))
    r = separation_bearing(x)[:, 0]
    for d in (rng.normal(size=(300, 2)), np.broadcast_to([0.7, 0.0], (300, 2)), None):
        expected = _linearizing_input_oracle(x, u_tilde, d, delta)
        np.testing.assert_array_equal(linearizing_input(x, u_tilde, d, delta), expected)
        np.testing.assert_array_equal(linearizing_input_unchecked(x, r, u_tilde, d, delta), expected)
    # one d for every row (no broadcast copy) is the same as the broadcast rows
    np.testing.assert_array_equal(linearizing_input_unchecked(x, r, u_tilde, np.array([0.7, 0.0]), delta),
                                  _linearizing_input_oracle(x, u_tilde, np.broadcast_to([0.7, 0.0], (300, 2)),
                                                            delta))


def test_check_separation():
    r = np.array([0.5, 1e-300])
    assert check_separation(r) is r
    with pytest.raises(ValueError, match="x1\\^2 \\+ x2\\^2 must be > 0"):
        check_separation(np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="x1\\^2 \\+ x2\\^2 must be > 0"):
        linearizing_input(np.array([[0.0, 0.0, 0.3]]), np.zeros((1, 2)), None, 0.2)


@pytest.mark.parametrize("delta", DELTAS)
def test_internal_dynamics_formula(delta):
    rng = np.random.default_rng(5)
    x = _states(50, seed=5)
    u_tilde = rng.normal(size=(50, 2))
    d = rng.normal(size=(50, 2))
    u = linearizing_input(x, u_tilde, d, delta)
    x3_dot = relative_dynamics(x, u, d, delta)[:, 2]
    np.testing.assert_allclose(
        internal_dynamics(separation_bearing(x), u_tilde, d, delta), x3_dot, atol=1e-10
    )


@pytest.mark.parametrize("v_l, delta", [(1.0, 0.2), (-1.0, 0.2), (0.5, -0.3), (-0.5, -0.3)])
def test_internal_dynamics_stable_iff_v_l_delta_positive(v_l, delta):
    """At u~ = 0, w_l = 0 the y3 dynamics linearise to y3' = -(v_l / delta) y3."""
    eps = 1e-6
    y = np.array([[1.5, 0.4, eps], [1.5, 0.4, -eps]])
    f = internal_dynamics(y, np.zeros(2), np.array([v_l, 0.0]), delta)
    slope = (f[0] - f[1]) / (2 * eps)
    assert slope == pytest.approx(-v_l / delta, rel=1e-6)
    assert (slope < 0) == (v_l * delta > 0)


def test_undefined_cases_raise():
    with pytest.raises(ValueError, match="delta"):
        linearizing_input([1.0, 0.0, 0.0], [0.0, 0.0], None, 0.0)
    with pytest.raises(ValueError, match="delta"):
        internal_dynamics([1.0, 0.0, 0.0], [0.0, 0.0], [1.0, 0.0], 0.0)
    with pytest.raises(ValueError, match="x1\\^2 \\+ x2\\^2"):
        decoupling_matrices(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.3]]), 0.2)
