"""Known answers for the leader models, the phi output, the exact steady formation and loop_radius."""

from __future__ import annotations

import numpy as np
import pytest

from vfl_env.sim.kinematics import relative_dynamics
from vfl_env.sim.linearization import (
    augmented_dynamics,
    augmented_step,
    discrete_observer_gain,
    discrete_state_feedback_gain,
    is_observable,
    is_stabilizable,
    linearize,
    loop_radius,
    regulator_equations,
    sampled_closed_loop,
    steady_formation,
)


@pytest.mark.parametrize("measure_phi", [False, True])
@pytest.mark.parametrize("s", [0.2, 1.0, 2.0])
def test_random_walk_model_is_observable_and_its_block_controllable(s, measure_phi):
    A, B, C = linearize(np.array([1.5, 1.0]), s, 0.2, "random_walk", measure_phi=measure_phi)
    assert A[3, 3] == A[4, 4] == 0.0 and C.shape == ((3, 5) if measure_phi else (2, 5))
    assert is_observable(A, C)
    assert is_stabilizable(A[:3, :3], B[:3])
    assert not is_stabilizable(A, B)  # the leader's constant velocities cannot be steered
    # the regulator equations do not involve the leader block: the same (Pi, Gamma) for both models
    A_d, B_d, _ = linearize(np.array([1.5, 1.0]), s, 0.2, "decaying")
    for x, y in zip(regulator_equations(A, B), regulator_equations(A_d, B_d), strict=True):
        np.testing.assert_allclose(x, y)


def test_random_walk_dynamics_hold_the_leader_velocities():
    xa = np.array([1.5, 1.0, 0.3, 0.7, 0.2])
    f = augmented_dynamics(xa, np.array([0.5, 0.1]), 1.0, 0.2, "random_walk")
    np.testing.assert_array_equal(f[3:], 0.0)
    np.testing.assert_allclose(f[:3], relative_dynamics(xa[:3], np.array([0.5, 0.1]), xa[3:], 0.2))
    np.testing.assert_allclose(augmented_step(xa, np.array([0.5, 0.1]), 1.0, 0.2, 0.05,
                                              leader_model="random_walk")[3:], xa[3:])
    with pytest.raises(ValueError, match="leader_model"):
        augmented_dynamics(xa, np.zeros(2), 1.0, 0.2, "constant")


@pytest.mark.parametrize("delta", [0.0, 0.2, -0.3])
def test_steady_formation_is_the_exact_rest_point(delta):
    slot = np.array([1.8, -0.7])
    for v_l, w_l in ((1.0, 0.3), (0.4, -0.1), (1.5, 0.0)):
        x3, u = steady_formation(slot, v_l, w_l, delta)
        rate = relative_dynamics(np.r_[slot, x3], u, np.array([v_l, w_l]), delta)
        np.testing.assert_allclose(rate, 0.0, atol=1e-12)
    # a turn too tight to hold the slot facing forward: the heading is clipped, not NaN
    x3, u = steady_formation(slot, 0.2, 1.0, delta)
    assert np.isfinite(u).all() and abs(np.sin(x3)) == pytest.approx(0.9)
    # its linearisation about (s, 0) is the regulator equations' (Pi, Gamma)
    s, eps = 1.0, 1e-6
    A, B, _ = linearize(slot, s, delta)
    Pi, Gamma = regulator_equations(A, B)
    x3, u = steady_formation(slot, s, eps, delta)
    np.testing.assert_allclose(x3 / eps, Pi[2, 1], rtol=1e-5)
    np.testing.assert_allclose((u - [s, 0.0]) / eps, Gamma[:, 1], rtol=1e-5)


@pytest.mark.parametrize("leader_model", ["decaying", "random_walk"])
def test_loop_radius_is_the_closed_loop_without_the_leader_block(leader_model):
    dt = 0.05
    A, B, C = linearize(np.array([1.5, 1.0]), 0.5, 0.2, leader_model, measure_phi=True)
    K = discrete_state_feedback_gain(A, B, dt, "lqr", Q=np.diag([100.0, 100.0, 11.0]))
    L = discrete_observer_gain(A, C, dt, "lqe", W=np.diag([1e-3] * 3 + [0.25] * 2),
                               V=np.diag([1e-4, 1e-4, 1e-2]))
    eig = np.sort(np.abs(np.linalg.eigvals(sampled_closed_loop(A, B, C, K, L, dt))))
    leader = np.exp(np.diag(A)[3:] * dt)
    rest = list(eig)
    for z in leader:  # remove the leader block's two eigenvalues
        rest.pop(int(np.argmin(np.abs(np.array(rest) - z))))
    assert loop_radius(A, B, C, K, L, dt) == pytest.approx(max(rest), abs=1e-9)
    assert loop_radius(A, B, C, K, L, dt) < 1.0
