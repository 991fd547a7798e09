"""Known answers for the central panoramic camera model (eqs. 1-4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vfl_env.sim import camera

finite = st.floats(-20, 20, allow_nan=False)


def test_point_on_optical_axis_maps_to_image_centre():
    for xi in (0.0, 0.5, 1.0):
        raw = camera.project_ground(np.array([0.0, 0.0]), zeta=1.3, xi=xi)
        assert np.allclose(raw, 0.0)
        assert np.allclose(camera.unwarp_ground(raw, xi), 0.0)


def test_parabolic_known_value():
    # xi = 1, ground point 1 m away with the camera 1 m up: 1 / (1 + sqrt(2))
    raw = camera.project_ground(np.array([1.0, 0.0]), zeta=1.0, xi=1.0)
    assert raw == pytest.approx([1 / (1 + np.sqrt(2)), 0.0])


def test_xi_zero_is_perspective():
    q = np.array([0.3, -0.7, -2.0])
    assert np.allclose(camera.project(q, 0.0), q[:2] / 2.0)


@settings(max_examples=200, deadline=None)
@given(q1=finite, q2=finite, depth=st.floats(0.05, 10), xi=st.floats(0, 1))
def test_unwarp_of_projection_is_perspective(q1, q2, depth, xi):
    """ERRATA: -pi_2(pi_1(q)) = (q1, q2) / (-q3) for every point below the camera."""
    q = np.array([q1, q2, -depth])
    p = camera.project(q, xi)
    assert camera.lift(p, xi) < 0
    assert np.allclose(-camera.unwarp(p, xi), camera.perspective(q), rtol=1e-9, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(q1=finite, q2=finite, zeta=st.floats(0.1, 3), xi=st.floats(0, 1))
def test_ground_plane_round_trip_is_linear_scaling(q1, q2, zeta, xi):
    q = np.array([q1, q2])
    p = camera.unwarp_ground(camera.project_ground(q, zeta, xi), xi)
    assert np.allclose(p, camera.ground_to_image(q, zeta), rtol=1e-9, atol=1e-9)
    assert np.allclose(camera.image_to_ground(p, zeta), q, rtol=1e-9, atol=1e-9)


def test_far_ground_points_approach_the_horizon_circle():
    for xi in (0.5, 1.0):
        r = camera.raw_radius_of_range(1e7, zeta=1.0, xi=xi)
        assert r < camera.horizon_radius(xi)
        assert r == pytest.approx(1 / xi, rel=1e-6)
    assert camera.horizon_radius(0.0) == np.inf


def test_batched_shapes():
    q = np.random.default_rng(0).normal(size=(4, 5, 2))
    assert camera.project_ground(q, 1.0, 0.8).shape == (4, 5, 2)
