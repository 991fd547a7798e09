"""Property tests (hypothesis) of the camera, the kinematics, the world and the envs.

Each property is checked on the numpy oracle functions and on the compiled world where it applies.
Examples are few and deadlines off: the kernel is compiled once per process.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vfl_env import FollowTheLeaderEnv, FormationVectorEnv
from vfl_env.sim import camera, kinematics, make_config
from vfl_env.sim.world import World

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])

unit = st.floats(0.0, 1.0)
coord = st.floats(-1e3, 1e3)
angle = st.floats(-1e3, 1e3)
pose = st.tuples(coord, coord, angle)


# ------------------------------------------------------------------ camera
@FAST
@given(xi=unit, zeta=st.floats(0.05, 20.0), r=st.floats(0.0, 50.0), a=st.floats(-np.pi, np.pi))
def test_camera_round_trip_any_xi(xi, zeta, r, a):
    """unwarp_ground(project_ground(q)) = q / zeta for any xi in [0, 1] (ground points within 50 zeta)."""
    q = np.array([r * zeta * np.cos(a), r * zeta * np.sin(a)])
    raw = camera.project_ground(q, zeta, xi)
    assert np.all(np.isfinite(raw))
    if xi > 0:  # the ground maps inside the horizon circle
        assert np.hypot(*raw) < camera.horizon_radius(xi)
    back = camera.unwarp_ground(raw, xi)
    np.testing.assert_allclose(back, q / zeta, rtol=1e-9, atol=1e-9 * (1 + r))


@FAST
@given(xi=unit, zeta=st.floats(0.05, 20.0), rho=st.floats(0.0, 1e3))
def test_raw_radius_matches_the_projection(xi, zeta, rho):
    raw = camera.project_ground(np.array([rho, 0.0]), zeta, xi)
    np.testing.assert_allclose(np.hypot(*raw), camera.raw_radius_of_range(rho, zeta, xi), rtol=1e-12)


# -------------------------------------------------------------- kinematics
@FAST
@given(p=pose, v=st.floats(-5, 5), w=st.floats(-10, 10), dt=st.floats(1e-3, 0.5))
def test_two_steps_of_dt_equal_one_of_2dt(p, v, w, dt):
    """The arcs are exact: holding (v, w) for dt twice is holding it for 2 dt."""
    p = np.array(p)
    p[2] = kinematics.wrap_angle(p[2])
    twice = kinematics.unicycle_step(kinematics.unicycle_step(p, v, w, dt), v, w, dt)
    once = kinematics.unicycle_step(p, v, w, 2 * dt)
    np.testing.assert_allclose(twice[:2], once[:2], rtol=0, atol=1e-9 * (1 + np.abs(p[:2]).max()))
    assert abs(kinematics.wrap_angle(twice[2] - once[2])) < 1e-9


@FAST
@given(leader=pose, follower=pose, move=pose, delta=st.floats(-0.5, 0.5))
def test_relative_state_invariant_under_rigid_motion(leader, follower, move, delta):
    """Rotating and translating the whole world leaves every relative state unchanged."""
    leader, follower, (tx, ty, rot) = np.array(leader), np.array(follower), move
    c, s = np.cos(rot), np.sin(rot)

    def moved(p):
        return np.array([c * p[0] - s * p[1] + tx, s * p[0] + c * p[1] + ty, p[2] + rot])

    a = kinematics.relative_state(leader, follower, delta)
    b = kinematics.relative_state(moved(leader), moved(follower), delta)
    scale = 1 + np.abs(leader[:2] - follower[:2]).max()
    np.testing.assert_allclose(a[:2], b[:2], rtol=0, atol=1e-8 * scale)
    assert abs(kinematics.wrap_angle(a[2] - b[2])) < 1e-9


@FAST
@given(x=st.floats(-1e6, 1e6) | st.sampled_from([np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0]))
def test_wrap_angle_lands_in_half_open_interval(x):
    y = float(kinematics.wrap_angle(x))
    assert -np.pi <= y < np.pi
    assert abs(np.sin(y) - np.sin(x)) < 1e-6 and abs(np.cos(y) - np.cos(x)) < 1e-6


# ------------------------------------------------------------------- world
def _world(dt, **kw):
    return World(make_config(maneuver="circle", dt=dt, n_followers=2, formation="wedge",
                             desired=(1.5, 1.0), r_max=50.0, **kw), batch=1)


@SLOW
@given(a=st.tuples(st.floats(-1, 1), st.floats(-1, 1)), dt=st.floats(0.005, 0.05), seed=st.integers(0, 2**31))
def test_world_two_steps_of_dt_equal_one_of_2dt(a, dt, seed):
    """The compiled world's followers move on exact arcs too (held action, circle leader)."""
    rel = np.array([1.5, 1.0, 0.1])
    poses = []
    for step_dt, steps in ((dt, 2), (2 * dt, 1)):
        world = _world(step_dt)
        world.seed([0], [seed])
        world.reset([0], relative_state=rel)
        for _ in range(steps):
            world.step(np.broadcast_to(np.array(a), (1, 2, 2)))
        assert not world.terminated.any()
        poses.append(world.poses.copy())
    np.testing.assert_allclose(poses[0][..., :2], poses[1][..., :2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(kinematics.wrap_angle(poses[0][..., 2] - poses[1][..., 2]), 0, atol=1e-9)


@SLOW
@given(move=st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4), st.floats(-np.pi, np.pi)),
       seed=st.integers(0, 2**31), noise=st.floats(0, 2))
def test_world_invariant_under_rigid_motion(move, seed, noise):
    """Moving the leader's start pose moves the whole world: relative states and observations
    (same seed, same noise) are unchanged, step after step."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (10, 1, 2, 2))
    out = []
    for lead in ((0.0, 0.0, 0.0), move):
        world = _world(0.05, noise_std=noise)
        world.seed([0], [seed])
        world.reset([0], leader_pose=lead)
        rels, obs = [world.relative_state.copy()], [world.obs.copy()]
        for a in actions:
            world.step(a)
            rels.append(world.relative_state.copy())
            obs.append(world.obs.copy())
        out.append((np.array(rels), np.array(obs)))
    (r0, o0), (r1, o1) = out
    np.testing.assert_allclose(r0[..., :2], r1[..., :2], rtol=0, atol=1e-7)
    np.testing.assert_allclose(kinematics.wrap_angle(r0[..., 2] - r1[..., 2]), 0, atol=1e-9)
    np.testing.assert_allclose(o0, o1, rtol=0, atol=1e-4)


@SLOW
@given(seed=st.integers(0, 2**31), lead=st.tuples(coord, coord, st.floats(-1e6, 1e6)))
def test_world_angles_stay_wrapped(seed, lead):
    """Every heading in the world and every relative x3 stay in [-pi, pi), whatever the start."""
    rng = np.random.default_rng(seed)
    world = _world(0.1)
    world.seed([0], [seed])
    world.reset([0], leader_pose=lead)
    for _ in range(30):
        world.step(rng.uniform(-3, 3, (1, 2, 2)))
        theta = np.concatenate([world.poses[..., 2].ravel(), world.relative_state[..., 2].ravel()])
        assert np.all((theta >= -np.pi) & (theta < np.pi)), theta


# -------------------------------------------------------------------- envs
configs = st.fixed_dictionaries({
    "maneuver": st.sampled_from(["paper", "straight", "circle", "weave", "figure_eight", "stop_and_go",
                                 "random"]),
    "sensing": st.sampled_from(["pose", "position", "panoramic"]),
    "leader_velocity": st.sampled_from(["hidden", "known"]),
    "xi": unit,
    "zeta": st.floats(0.2, 5.0),
    "delta": st.floats(-0.5, 0.5),
    "marker_baseline": st.floats(0.01, 1.0),
    "focal_px": st.floats(10.0, 2000.0),
    "noise_std": st.floats(0.0, 10.0),
    "dropout": st.floats(0.0, 0.99),
    "dt": st.floats(0.005, 0.3),
    "r_min": st.floats(0.05, 1.7),
    "r_max": st.floats(1.9, 20.0),
    "v_max": st.floats(0.1, 10.0),
    "w_max": st.floats(0.1, 10.0),
    "start_spread": st.tuples(st.floats(0, 0.1), st.floats(0, 0.1), st.floats(0, 1.0)),
})


@SLOW
@given(config=configs, seed=st.integers(0, 2**31))
def test_single_env_observations_always_finite(config, seed):
    """Any valid config, random (also out-of-box) actions, through ends and resets: every
    observation and reward is finite and inside the observation space's bounds."""
    env = FollowTheLeaderEnv(**config)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    space = env.observation_space
    for _ in range(40):
        assert np.all(np.isfinite(obs)) and space.contains(obs), obs
        obs, reward, term, trunc, _ = env.step(rng.uniform(-1.5, 1.5, 2))
        assert np.isfinite(reward)
        if term or trunc:
            assert np.all(np.isfinite(obs))
            obs, _ = env.reset()


@SLOW
@given(config=configs, seed=st.integers(0, 2**31), n=st.integers(1, 3))
def test_formation_vector_env_observations_always_finite(config, seed, n):
    env = FormationVectorEnv(num_envs=2, n_followers=n, formation="chain", desired=(1.5, 1.0), **config)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for _ in range(30):
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        obs, reward, *_ = env.step(rng.uniform(-1.5, 1.5, (2, n, 2)))
        assert np.all(np.isfinite(reward))


@pytest.mark.parametrize("xi", [0.0, 0.5, 1.0])
def test_round_trip_edges(xi):
    """At the camera's foot (q = 0) and far away the round trip still holds."""
    for q in (np.zeros(2), np.array([30.0, -40.0])):
        np.testing.assert_allclose(camera.unwarp_ground(camera.project_ground(q, 1.0, xi), xi), q, atol=1e-9)


gaps = st.fixed_dictionaries({
    "latency_steps": st.integers(0, 5),
    "latency_jitter": st.integers(0, 3),
    "actuator_tau": st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
    "accel_max": st.tuples(st.floats(0.0, 20.0), st.floats(0.0, 20.0)),
    "slip_std": st.tuples(st.floats(0.0, 0.5), st.floats(0.0, 0.5)),
    "calibration_error": st.floats(0.0, 0.99),
})


@SLOW
@given(config=configs, gap=gaps, seed=st.integers(0, 2**31))
def test_observations_stay_finite_and_in_bounds_with_the_reality_gap(config, gap, seed):
    """Any valid config with any reality gap (a true camera up to 99 % off the nominal one, whose
    image the nominal camera unwarps): observations finite and inside the space, rewards finite."""
    env = FormationVectorEnv(num_envs=2, n_followers=2, formation="chain", desired=(1.5, 1.0), **config,
                             **gap)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for _ in range(30):
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs), obs
        obs, reward, *_ = env.step(rng.uniform(-1.5, 1.5, (2, 2, 2)))
        assert np.all(np.isfinite(reward))
