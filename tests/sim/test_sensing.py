import numpy as np
import pytest

from vfl_env.sim.config import make_config
from vfl_env.sim.kinematics import follower_pose_from_relative
from vfl_env.sim.maneuvers import Straight
from vfl_env.sim.sensing import corrupt, measurement, raw_markers
from vfl_env.sim.world import World


@pytest.mark.parametrize("xi, zeta", [(1.0, 1.0), (0.5, 0.7), (0.0, 2.0)])
def test_noise_free_measurement_is_the_relative_state_over_zeta(xi, zeta):
    leader = np.array([3.0, 1.0, 0.4])
    rel = np.array([1.7, -0.6, 0.25])
    follower = follower_pose_from_relative(leader, rel, 0.2)
    raw = raw_markers(leader, follower, 0.2, 0.3, zeta, xi)
    p, phi = measurement(raw, xi)
    assert np.allclose(p, rel[:2] / zeta)
    assert phi == pytest.approx(rel[2])


def test_pixel_noise_has_the_requested_std():
    config = make_config(noise_std=2.0, focal_px=200.0)
    world = World(config, batch=1)
    world.seed([0], [0])
    world.reset([0])
    errors = []
    for _ in range(2000):
        world.step(np.zeros((1, 1, 2)))
        truth = raw_markers(world.poses[:, 0], world.poses[:, 1], config.delta, config.marker_baseline,
                            config.zeta, config.xi)
        errors.append((world.raw[:, 0] - truth).reshape(-1, 2))
    errors = np.concatenate(errors)
    std = np.std(errors) * config.focal_px
    assert std == pytest.approx(2.0, rel=0.05)
    assert abs(np.corrcoef(errors[:, 0], errors[:, 1])[0, 1]) < 0.1  # u and v noise independent


def test_dropout_holds_the_last_measurement():
    raw = np.full((1, 2, 2), 0.3)
    held = np.zeros((1, 2, 2))
    seen = np.array([[True, False]])
    out = corrupt(raw, held, np.zeros_like(raw), seen, 0.0, 1.0, 1.0, 4.0)
    assert np.allclose(out[0, 0], 0.3) and np.allclose(out[0, 1], 0.0)


def test_noise_beyond_the_horizon_is_pulled_back():
    raw = np.array([[[0.999, 0.0], [0.5, 0.0]]])
    out = corrupt(raw, raw, np.array([[[10.0, 0.0], [0.0, 0.0]]]), np.ones((1, 2), bool), 0.01,
                  1.0, 1.0, 4.0)
    p, _ = measurement(out, 1.0)
    assert np.all(np.isfinite(p)) and np.linalg.norm(p) <= 400.0 + 1e-6


def test_dropout_rate():
    config = make_config(dropout=0.3, maneuver=Straight(speed=0.0))  # nobody moves: no episode ends
    world = World(config, batch=20)
    world.seed(range(20), range(20))
    world.reset(range(20))
    seen = []
    for _ in range(100):
        world.step(np.zeros((20, 1, 2)))
        seen.append(world.seen[:, 0].copy())
    assert world.alive.all()
    assert np.mean(seen) == pytest.approx(0.7**2, abs=0.03)  # each marker is seen with p = 0.7
