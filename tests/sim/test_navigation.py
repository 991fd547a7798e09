"""Known-answer tests for the navigation function of Sec. IV-A and its analytic gradient."""

from __future__ import annotations

import numpy as np
import pytest

from vfl_env.sim.navigation import navigation_function, navigation_gradient, navigation_gradient_unchecked

# (z_star, r_min, r_max, k1, k2)
PARAMS = [
    ((1.5, 0.0), 0.5, 3.0, 1.0, 1.0),
    ((1.0, 0.7), 0.3, 2.0, 5.0, 2.0),
    ((0.7, -2.5), 0.5, 3.0, 0.2, 0.5),
]


def _inside(z_star, r_min, r_max, n=500, seed=0):
    rng = np.random.default_rng(seed)
    margin = 1e-3 * (r_max - r_min)
    z1 = rng.uniform(r_min + margin, r_max - margin, n)
    return np.stack([z1, rng.uniform(-np.pi, np.pi, n)], axis=-1)


@pytest.mark.parametrize("z_star, r_min, r_max, k1, k2", PARAMS)
def test_value_zero_at_goal_and_in_unit_interval(z_star, r_min, r_max, k1, k2):
    args = (z_star, r_min, r_max, k1, k2)
    assert navigation_function(np.array(z_star), *args) == 0.0
    z = _inside(z_star, r_min, r_max)
    phi = navigation_function(z, *args)
    assert phi.shape == (500,)
    assert np.all((phi > 0.0) & (phi < 1.0))
    # tends to 1 at both boundaries; 2 pi periodic in the bearing
    edge = np.array([[r_min + 1e-9, z_star[1]], [r_max - 1e-9, z_star[1]]])
    assert np.all(navigation_function(edge, *args) > 1 - 1e-6)
    np.testing.assert_allclose(navigation_function(z + [0.0, 2 * np.pi], *args), phi)


def test_known_value():
    # chi = 1 * 0.5^2 / (1 * 1.5) + 1 * (1 - cos(pi/2)) = 1/6 + 1
    chi = 0.25 / 1.5 + 1.0
    assert navigation_function([2.0, np.pi / 2], [1.5, 0.0], 0.5, 3.0, 1.0, 1.0) == pytest.approx(
        chi / (1 + chi)
    )


@pytest.mark.parametrize("z_star, r_min, r_max, k1, k2", PARAMS)
def test_gradient_equals_finite_differences(z_star, r_min, r_max, k1, k2):
    args = (z_star, r_min, r_max, k1, k2)
    z = _inside(z_star, r_min, r_max, seed=1).reshape(25, 20, 2)
    grad = navigation_gradient(z, *args)
    assert grad.shape == z.shape
    eps = 1e-7
    for j in range(2):
        e = np.zeros(2)
        e[j] = eps
        fd = (navigation_function(z + e, *args) - navigation_function(z - e, *args)) / (2 * eps)
        np.testing.assert_allclose(grad[..., j], fd, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("z_star, r_min, r_max, k1, k2", PARAMS)
def test_critical_points_and_hessian(z_star, r_min, r_max, k1, k2):
    args = (z_star, r_min, r_max, k1, k2)
    zs = np.array(z_star)
    np.testing.assert_allclose(navigation_gradient(zs, *args), 0.0, atol=1e-15)
    # the saddle every navigation function on an annulus has
    np.testing.assert_allclose(navigation_gradient(zs + [0.0, np.pi], *args), 0.0, atol=1e-12)
    # nondegenerate minimum: Hessian = diag(2 k1 / D(z1*), k2)
    eps = 1e-6
    hess = np.stack(
        [
            (navigation_gradient(zs + e, *args) - navigation_gradient(zs - e, *args)) / (2 * eps)
            for e in np.eye(2) * eps
        ],
        axis=-1,
    )
    den = (r_max - zs[0]) * (zs[0] - r_min)
    np.testing.assert_allclose(hess, np.diag([2 * k1 / den, k2]), atol=1e-6)


@pytest.mark.parametrize("z_star, r_min, r_max, k1, k2", PARAMS)
def test_grows_toward_the_boundary(z_star, r_min, r_max, k1, k2):
    """phi increases monotonically from z* to either boundary and -grad phi points back to z*."""
    args = (z_star, r_min, r_max, k1, k2)
    t = np.linspace(0.0, 1.0, 2001)[1:-1]
    for end in (r_min, r_max):
        z = np.stack([z_star[0] + (end - z_star[0]) * t, np.full_like(t, z_star[1])], axis=-1)
        assert np.all(np.diff(navigation_function(z, *args)) > 0)
        grad = navigation_gradient(z, *args)
        assert np.all(np.sign(grad[:, 0]) == np.sign(end - z_star[0]))
        # the gradient stays bounded: its limit at the boundary is |D'| / (k1 a^2)
        limit = abs(r_max + r_min - 2 * end) / (k1 * (end - z_star[0]) ** 2)
        near = np.array([end + 1e-9 * np.sign(z_star[0] - end), z_star[1]])
        assert abs(navigation_gradient(near, *args)[0]) == pytest.approx(limit, rel=1e-6)
    bearing = np.stack([np.full_like(t, z_star[0]), z_star[1] + np.pi * t], axis=-1)
    assert np.all(np.diff(navigation_function(bearing, *args)) > 0)
    # descent direction everywhere (away from the saddle line)
    z = _inside(z_star, r_min, r_max, seed=2)
    dz = np.stack([z[:, 0] - z_star[0], np.angle(np.exp(1j * (z[:, 1] - z_star[1])))], axis=-1)
    assert np.all(np.sum(navigation_gradient(z, *args) * dz, axis=-1) > 0)


def test_gradient_magnitude_need_not_be_monotone():
    """Documented behaviour: with a large k1 the gradient peaks inside and decays to the limit."""
    z_star, r_min, r_max, k1, k2 = PARAMS[1]
    t = np.linspace(0.0, 1.0, 2001)[1:-1]
    z = np.stack([z_star[0] + (r_max - z_star[0]) * t, np.full_like(t, z_star[1])], axis=-1)
    g = np.abs(navigation_gradient(z, z_star, r_min, r_max, k1, k2)[:, 0])
    assert g.max() > 2 * g[-1]


@pytest.mark.parametrize("fn", [navigation_function, navigation_gradient])
def test_outside_the_annulus_raises(fn):
    args = ((1.5, 0.0), 0.5, 3.0, 1.0, 1.0)
    for z1 in (0.5, 3.0, 0.1, 4.0, np.nan):
        with pytest.raises(ValueError, match="z1 = .* not strictly inside"):
            fn(np.array([[1.0, 0.0], [z1, 0.0]]), *args)
    with pytest.raises(ValueError, match="z_star"):
        fn([1.0, 0.0], (3.5, 0.0), 0.5, 3.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="r_min"):
        fn([1.0, 0.0], (1.5, 0.0), 3.0, 0.5, 1.0, 1.0)
    with pytest.raises(ValueError, match="k1"):
        fn([1.0, 0.0], (1.5, 0.0), 0.5, 3.0, 0.0, 1.0)


@pytest.mark.parametrize("z_star, r_min, r_max, k1, k2", PARAMS)
def test_unchecked_gradient_is_the_checked_one_bit_for_bit(z_star, r_min, r_max, k1, k2):
    z = _inside(z_star, r_min, r_max, seed=3)
    star = np.broadcast_to(np.asarray(z_star, dtype=float), z.shape)
    got = navigation_gradient_unchecked(z, star, r_min, r_max, k1, k2)
    np.testing.assert_array_equal(got, navigation_gradient(z, z_star, r_min, r_max, k1, k2))
    # against the formula of the docstring, written out here
    a, den = z[:, 0] - star[:, 0], (r_max - z[:, 0]) * (z[:, 0] - r_min)
    chi = k1 * a**2 / den + k2 * (1.0 - np.cos(z[:, 1] - star[:, 1]))
    scale = 1.0 / (1.0 + chi) ** 2
    dden = r_max + r_min - 2.0 * z[:, 0]
    np.testing.assert_array_equal(got[:, 0], scale * k1 * (2.0 * a * den - a**2 * dden) / den**2)
    np.testing.assert_array_equal(got[:, 1], scale * k2 * np.sin(z[:, 1] - star[:, 1]))
