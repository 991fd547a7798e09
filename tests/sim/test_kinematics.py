"""Exact unicycle integration and the corrected eq. 19 against world-frame finite differences."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vfl_env.sim.kinematics import (
    follower_pose_from_relative,
    input_matrix,
    relative_dynamics,
    relative_state,
    unicycle_step,
    wrap_angle,
)


def printed_eq19(x, u, d, delta):
    """Eq. 19 as printed in the paper: the w_f column of rows 1-2 has the wrong sign."""
    f = np.array([[-1.0, -x[1]], [0.0, x[0] + delta], [0.0, -1.0]])
    g = np.array([[np.cos(x[2]), 0.0], [np.sin(x[2]), 0.0], [0.0, 1.0]])
    return f @ u + g @ d


def test_straight_line():
    pose = unicycle_step(np.array([1.0, 2.0, np.pi / 2]), 0.5, 0.0, 4.0)
    assert np.allclose(pose, [1.0, 4.0, np.pi / 2])


def test_circle_of_radius_v_over_w():
    v, w, dt = 1.2, 0.4, 0.37
    pose = np.zeros(3)
    centre = np.array([0.0, v / w])
    for _ in range(200):
        pose = unicycle_step(pose, v, w, dt)
        assert np.linalg.norm(pose[:2] - centre) == pytest.approx(v / w, abs=1e-9)
    period = 2 * np.pi / w
    assert np.allclose(unicycle_step(np.zeros(3), v, w, period), np.zeros(3), atol=1e-9)


def test_zero_turn_rate_limit_is_continuous():
    pose = np.array([0.3, -0.1, 0.7])
    assert np.allclose(unicycle_step(pose, 1.0, 1e-12, 0.5), unicycle_step(pose, 1.0, 0.0, 0.5))


def test_unicycle_step_matches_ode_integration():
    pose, v, w, dt = np.array([0.2, 0.1, 2.9]), 0.8, -1.3, 0.9
    sol = solve_ivp(lambda t, s: [v * np.cos(s[2]), v * np.sin(s[2]), w], (0, dt), pose,
                    rtol=1e-12, atol=1e-12)
    exact = sol.y[:, -1]
    got = unicycle_step(pose, v, w, dt)
    assert np.allclose(got[:2], exact[:2], atol=1e-9)
    assert wrap_angle(got[2] - exact[2]) == pytest.approx(0.0, abs=1e-9)


def test_relative_state_round_trip():
    rng = np.random.default_rng(1)
    leader = rng.normal(size=(10, 3))
    rel = rng.normal(size=(10, 3))
    rel[:, 2] = wrap_angle(rel[:, 2])
    follower = follower_pose_from_relative(leader, rel, delta=0.3)
    assert np.allclose(relative_state(leader, follower, delta=0.3), rel)


def test_leader_straight_ahead_of_camera():
    # follower at origin heading +x, camera delta ahead: a leader 2 m ahead is at x1 = 2 - delta
    rel = relative_state(np.array([2.0, 0.0, 0.0]), np.zeros(3), delta=0.25)
    assert np.allclose(rel, [1.75, 0.0, 0.0])


def _finite_difference(delta, seed):
    rng = np.random.default_rng(seed)
    leader = rng.uniform(-3, 3, 3)
    follower = rng.uniform(-3, 3, 3)
    u = rng.uniform(-1.5, 1.5, 2)
    d = rng.uniform(-1.5, 1.5, 2)
    h = 1e-5
    plus = relative_state(unicycle_step(leader, *d, h), unicycle_step(follower, *u, h), delta)
    minus = relative_state(unicycle_step(leader, *d, -h), unicycle_step(follower, *u, -h), delta)
    diff = (plus - minus) / (2 * h)
    diff[2] = wrap_angle(plus[2] - minus[2]) / (2 * h)
    return relative_state(leader, follower, delta), u, d, diff


@pytest.mark.parametrize("delta", [0.0, 0.2, -0.35])
@pytest.mark.parametrize("seed", range(20))
def test_corrected_eq19_matches_world_finite_differences(delta, seed):
    x, u, d, fd = _finite_difference(delta, seed)
    assert np.allclose(relative_dynamics(x, u, d, delta), fd, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_printed_eq19_fails_the_same_check(seed):
    x, u, d, fd = _finite_difference(0.2, seed)
    assert not np.allclose(printed_eq19(x, u, d, 0.2), fd, atol=1e-3)


def test_zero_order_hold_simulation_is_exact():
    """Integrating eq. 19 with held (u, d) equals the relative state of the two exact arcs."""
    delta, dt = 0.2, 0.5
    leader, follower = np.array([1.0, 2.0, 0.3]), np.array([-0.5, 0.4, -0.2])
    u, d = np.array([0.9, -0.7]), np.array([1.1, 0.4])
    x0 = relative_state(leader, follower, delta)
    sol = solve_ivp(lambda t, x: relative_dynamics(x, u, d, delta), (0, dt), x0, rtol=1e-12, atol=1e-12)
    after = relative_state(unicycle_step(leader, *d, dt), unicycle_step(follower, *u, dt), delta)
    assert np.allclose(sol.y[:2, -1], after[:2], atol=1e-8)
    assert wrap_angle(sol.y[2, -1] - after[2]) == pytest.approx(0.0, abs=1e-8)


def test_turning_left_moves_the_leader_right_in_the_image():
    """The sign the paper's printed eq. 19 gets wrong: for a leader dead ahead, w_f > 0 makes x2' < 0."""
    x = np.array([2.0, 0.0, 0.0])
    assert (input_matrix(x, 0.1) @ np.array([0.0, 1.0]))[1] < 0
