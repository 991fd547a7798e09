"""What is drawn where: the leader at its pose, followers, and the markers in the camera inset."""

from __future__ import annotations

import numpy as np
import pytest

import vfl_env
from vfl_env import formation_v1
from vfl_env.render import configure, style
from vfl_env.sim.sensing import raw_markers


def _near(frame: np.ndarray, color, tol: int = 14) -> np.ndarray:
    """Mask of pixels within ``tol`` (each channel) of ``color``."""
    return np.all(np.abs(frame.astype(int) - np.asarray(color)) <= tol, axis=-1)


def _disk(shape, center, radius) -> np.ndarray:
    rows, cols = np.indices(shape[:2])
    return (cols + 0.5 - center[0]) ** 2 + (rows + 0.5 - center[1]) ** 2 <= radius**2


def _box(shape, box) -> np.ndarray:
    rows, cols = np.indices(shape[:2])
    return (cols >= box[0]) & (cols < box[2]) & (rows >= box[1]) & (rows < box[3])


def _run(env, steps, action=(0.5, 0.0)):
    for _ in range(steps):
        env.step(np.asarray(action, dtype=np.float32))


def test_world_to_pixel_round_trips_and_has_y_up():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    renderer = configure(env)
    env.reset(seed=0)
    env.render()
    view = renderer.view
    xy = np.array([[0.3, -1.2], [4.0, 2.5]])
    assert np.allclose(view.to_world(view.to_pixel(xy)), xy)
    up = view.to_pixel(np.array([0.0, 1.0])) - view.to_pixel(np.array([0.0, 0.0]))
    assert up[0] == 0 and up[1] == pytest.approx(-view.scale)


@pytest.mark.parametrize("leader_pose", [(0.0, 0.0, 0.0), (3.0, -2.0, 0.7), (-5.0, 4.0, -2.5)])
def test_leader_is_drawn_where_its_pose_says_and_nowhere_far_away(leader_pose):
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array", maneuver="circle")
    renderer = configure(env)
    env.reset(seed=1, options={"leader_pose": leader_pose})
    _run(env, 25)
    frame = env.render()
    view = renderer.view
    leader = env.world.poses[0, 0]
    px = view.to_pixel(leader[:2])
    red = _near(frame, style.LEADER) & _box(frame.shape, view.box)
    body = _disk(frame.shape, px, 0.4 * view.scale)
    assert red[body].sum() >= 15  # the leader's arrowhead around its axle
    assert red[~_disk(frame.shape, px, 0.6 * view.scale)].sum() == 0
    # its nose points along its heading: the centre line is red ahead of the axle, not behind it
    # (behind lies the arrowhead's notch)
    heading = np.array([np.cos(leader[2]), np.sin(leader[2])])
    ahead = view.to_pixel(leader[:2] + 0.15 * heading)
    behind = view.to_pixel(leader[:2] - 0.13 * heading)
    assert red[_disk(frame.shape, ahead, 2.0)].sum() >= 3
    assert red[_disk(frame.shape, behind, 2.0)].sum() == 0


def test_each_follower_is_drawn_at_its_pose_in_its_colour():
    env = formation_v1.parallel_env(n_followers=3, render_mode="rgb_array", formation="wedge",
                                    desired=[(1.5, 1.2), (1.5, -1.2), (2.5, 0.0)])
    renderer = configure(env)
    env.reset(seed=3)
    frame = env.render()
    for i in range(3):
        px = renderer.view.to_pixel(env.world.poses[0, i + 1, :2])
        mine = _near(frame, style.follower_color(i)) & _box(frame.shape, renderer.view.box)
        assert mine[_disk(frame.shape, px, 0.4 * renderer.view.scale)].sum() >= 15


def test_camera_keeps_every_live_robot_in_view_even_when_the_formation_stretches():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    renderer = configure(env)
    env.reset(seed=0, options={"relative_state": (3.9, 0.0, 0.0), "leader_pose": (40.0, -7.0, 1.0)})
    env.render()
    x0, y0, x1, y1 = renderer.view.box
    for pose in env.world.poses[0]:
        col, row = renderer.view.to_pixel(pose[:2])
        assert x0 < col < x1 and y0 < row < y1


def test_inset_shows_the_measured_markers_where_world_raw_puts_them():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    renderer = configure(env)
    env.reset(seed=0)
    _run(env, 10)
    frame = env.render()
    world, iv = env.world, renderer.inset_view
    c = env.config
    truth = raw_markers(world.poses[0, 0], world.poses[0, 1], c.delta, c.marker_baseline, c.zeta, c.xi)
    assert np.allclose(world.raw[0, 0], truth)  # no noise: measurement = camera model
    axle = iv.to_pixel(world.raw[0, 0, 0])
    assert np.linalg.norm(axle - np.array(iv.center)) < iv.radius
    red = _near(frame, style.LEADER) & _box(frame.shape, renderer.layout.panel_box)
    inset = _disk(frame.shape, iv.center, iv.radius)
    assert red[_disk(frame.shape, axle, 3.0)].sum() >= 4
    assert red[inset & ~_disk(frame.shape, axle, 8.0)].sum() == 0


@pytest.mark.parametrize("rel, direction", [((2.0, 0.0, 0.0), (0, -1)), ((0.3, 2.0, 0.0), (-1, 0)),
                                            ((0.3, -2.0, 0.0), (1, 0))])
def test_inset_has_forward_up_and_left_on_the_left(rel, direction):
    """A leader straight ahead appears above the inset's centre; one on the left, left of it."""
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    renderer = configure(env)
    env.reset(seed=0, options={"relative_state": rel})
    frame = env.render()
    iv = renderer.inset_view
    offset = iv.to_pixel(env.world.raw[0, 0, 0]) - np.array(iv.center)
    assert np.dot(offset, direction) > 0.9 * np.linalg.norm(offset) > 20
    red = _near(frame, style.LEADER) & _disk(frame.shape, iv.center, iv.radius)
    rows, cols = np.nonzero(red)
    mean = np.array([cols.mean(), rows.mean()]) - np.array(iv.center)
    assert np.dot(mean, direction) > 0.9 * np.linalg.norm(mean)


def test_inset_draws_the_noisy_measurement_not_the_noise_free_projection():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array", noise_std=40.0)
    renderer = configure(env)
    env.reset(seed=0)
    world, iv, c = env.world, renderer.inset_view, env.config
    for _ in range(50):
        _run(env, 1)
        truth = raw_markers(world.poses[0, 0], world.poses[0, 1], c.delta, c.marker_baseline, c.zeta, c.xi)
        meas_px, truth_px = iv.to_pixel(world.raw[0, 0, 0]), iv.to_pixel(truth[0])
        if np.linalg.norm(meas_px - truth_px) > 12 and np.linalg.norm(meas_px - iv.center) < iv.radius - 6:
            break
    else:
        pytest.fail("no step put the noisy marker far enough from the true one")
    frame = env.render()
    red = _near(frame, style.LEADER)
    assert red[_disk(frame.shape, meas_px, 3.0)].sum() >= 4
    assert red[_disk(frame.shape, truth_px, 3.0)].sum() == 0  # the truth is only a faint ring


def test_dropped_markers_are_drawn_hollow():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array", dropout=0.9)
    renderer = configure(env)
    env.reset(seed=0)
    for _ in range(50):
        _run(env, 1)
        if not env.world.seen[0, 0]:
            break
    frame = env.render()
    assert not env.world.seen[0, 0]
    axle = renderer.inset_view.to_pixel(env.world.raw[0, 0, 0])
    assert _near(frame, style.LEADER)[_disk(frame.shape, axle, 3.0)].sum() == 0
    assert _near(frame, (200, 200, 200), 30)[_disk(frame.shape, axle, 5.0)].sum() >= 3


def test_trails_grow_per_step_and_restart_on_reset():
    env = vfl_env.FollowTheLeaderEnv(render_mode="rgb_array")
    renderer = configure(env, trail_seconds=0.5)  # 0.5 s / dt 0.05 = 10 steps, plus the start
    env.reset(seed=0)
    for _ in range(20):
        env.render()
        env.render()  # the same step twice is recorded once
        _run(env, 1)
    env.render()
    trail = renderer.trail()
    assert trail.shape == (11, 2, 3)
    assert np.array_equal(trail[-1], env.world.poses[0])
    env.reset(seed=0)
    env.render()
    assert renderer.trail().shape == (1, 2, 3)


def test_other_frame_sizes():
    env = formation_v1.parallel_env(n_followers=4, render_mode="rgb_array")
    configure(env, 320, 240)
    env.reset(seed=0)
    assert env.render().shape == (240, 320, 3)
    with pytest.raises(ValueError, match="width"):
        configure(env, 100, 240)
