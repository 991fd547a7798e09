"""The reality gap in the world (latency, actuator lag, slew limits, slip, calibration error): each
against its definition (docs/model.md), with known answers where there is one.

The kernel against an independent numpy implementation of the same definitions, on random
configs: tests/sim/test_kernel.py::test_kernel_matches_the_oracle_with_the_reality_gap.
"""

import numpy as np
import pytest

from vfl_env.sim import camera, kernel, noise
from vfl_env.sim.config import GAP_KEYWORDS, make_config
from vfl_env.sim.kinematics import relative_state, unicycle_step
from vfl_env.sim.world import World

# wide limits and a gentle leader: no follower ends within the runs below
OPEN = {"r_max": 1e3, "max_steps": 10**6, "maneuver": "weave", "start_spread": (0.3, 0.3, 0.2)}


def _world(batch=3, seed=0, **kw):
    w = World(make_config(**{**OPEN, **kw}), batch)
    w.seed(range(batch), range(seed, seed + batch))
    w.reset(range(batch))
    return w


def _stream(steps, actions, **kw):
    """Observations (steps + 1, B, N, D) and the world, for open-loop ``actions``."""
    w = _world(batch=actions.shape[1], **kw)
    obs = [w.obs.copy()]
    for k in range(steps):
        w.step(actions[k])
        obs.append(w.obs.copy())
    assert w.alive.all()
    return np.stack(obs), w


def _actions(steps, b=3, n=1, seed=0):
    return np.random.default_rng(seed).uniform(-0.3, 0.3, (steps, b, n, 2)) + np.array([0.5, 0.0])


def test_every_gap_keyword_is_a_config_keyword_and_off_by_default():
    c = make_config()
    assert c.latency_steps == 0 and c.latency_jitter == 0 and c.calibration_error == 0
    assert c.actuator_tau == c.accel_max == c.slip_std == (0.0, 0.0)
    assert set(GAP_KEYWORDS) <= set(c.as_kwargs())
    assert make_config(actuator_tau=0.1).actuator_tau == (0.1, 0.1)  # one number sets both
    assert make_config(slip_std=np.array([0.1, 0.2])).slip_std == (0.1, 0.2)


# ------------------------------------------------------------------ latency
@pytest.mark.parametrize("sensing", ["pose", "position", "panoramic"])
@pytest.mark.parametrize("lat", [1, 3])
def test_latency_shifts_the_observation_stream_by_exactly_L(sensing, lat):
    """Same seed, same actions: the stream with latency L is the zero-latency one shifted by L
    steps, bit for bit (the first L steps see the reset frame); noise and dropout included."""
    kw = dict(sensing=sensing, noise_std=1.0, dropout=0.2, n_followers=2, formation="wedge")
    acts = _actions(40, n=2)
    ref, w0 = _stream(40, acts, **kw)
    late, w1 = _stream(40, acts, latency_steps=lat, **kw)
    np.testing.assert_array_equal(w0.poses, w1.poses)  # the observations do not steer anything here
    for k in range(41):
        np.testing.assert_array_equal(late[k], ref[max(k - lat, 0)])
    np.testing.assert_array_equal(w1.raw, w0.raw)  # World.raw is the frame taken this step


def test_the_known_leader_velocity_channel_is_not_delayed():
    kw = dict(leader_velocity="known", noise_std=1.0)
    acts = _actions(20)
    ref, _ = _stream(20, acts, **kw)
    late, _ = _stream(20, acts, latency_steps=2, **kw)
    np.testing.assert_array_equal(late[2:, ..., :3], ref[:-2, ..., :3])  # p1, p2, phi: the camera
    np.testing.assert_array_equal(late[..., 3:], ref[..., 3:])  # v_leader, w_leader, the slot: now


@pytest.mark.parametrize("lat,jitter", [(0, 2), (1, 3)])
def test_jitter_gives_the_newest_arrived_frame_aged_L_to_L_plus_J(lat, jitter):
    """Each frame arrives 0..J steps later than L; a follower sees the newest that has arrived: its
    age stays in L..L+J, observations never go back in time, and every age occurs."""
    kw = dict(sensing="panoramic", noise_std=2.0)  # every frame differs from every other
    steps = 300
    acts = _actions(steps, b=2)
    ref, _ = _stream(steps, acts, **kw)
    late, _ = _stream(steps, acts, latency_steps=lat, latency_jitter=jitter, **kw)
    cam = slice(0, 4)
    for b in range(2):
        frames = ref[:, b, 0, cam]
        src = []
        for k in range(steps + 1):
            hits = np.flatnonzero((frames == late[k, b, 0, cam]).all(-1))
            assert hits.size == 1, (b, k)
            src.append(int(hits[0]))
        src = np.array(src)
        age = np.arange(steps + 1) - src
        assert src[0] == 0 and np.all(np.diff(src) >= 0)
        assert np.all((src == 0) | ((age >= lat) & (age <= lat + jitter)))
        assert set(age[lat + jitter:]) == set(range(lat, lat + jitter + 1))


def test_latency_restarts_with_the_episode():
    w = _world(batch=2, latency_steps=3, noise_std=1.0)
    first = w.obs.copy()
    for _ in range(10):
        w.step(np.full((2, 1, 2), 0.5))
    w.reset([1])
    fresh = w.obs[1].copy()
    w.step(np.full((2, 1, 2), 0.5))
    np.testing.assert_array_equal(w.obs[1], fresh)  # steps 1..L of the new episode: its reset frame
    assert not np.array_equal(w.obs[0], first[0])


# ------------------------------------------------------------------ actuators
def test_lag_step_response_matches_its_closed_form():
    """From rest, a constant command U: the applied velocity over step k is U (1 - e^(-k dt / tau)),
    for v and w with their own tau; the state restarts at 0 with the episode."""
    dt, tau = 0.05, (0.2, 0.07)
    w = _world(batch=1, dt=dt, actuator_tau=tau)
    cmd = np.array([[[0.5, -0.25]]])
    u = cmd[0, 0] * (w.config.v_max, w.config.w_max)
    for _ in range(2):  # two episodes
        for k in range(1, 41):
            w.step(cmd)
            want = u * (1 - np.exp(-k * dt / np.array(tau)))
            np.testing.assert_allclose(w.applied[0, 0], want, rtol=1e-12, atol=1e-15)
            np.testing.assert_array_equal(w.applied, w.velocity[:, 1:])
        w.reset([0])
        assert np.all(w.actuator == 0)


def test_tau_zero_on_one_channel_applies_that_command_at_once():
    w = _world(batch=1, actuator_tau=(0.3, 0.0))
    w.step(np.array([[[0.5, 0.4]]]))
    assert w.applied[0, 0, 1] == 0.4 * w.config.w_max
    assert 0 < w.applied[0, 0, 0] < 0.5 * w.config.v_max


@pytest.mark.parametrize("tau", [(0.0, 0.0), (0.1, 0.2)])
def test_slew_limits_hold_after_the_lag(tau):
    acc = (1.5, 4.0)
    dt = 0.05
    w = _world(batch=4, dt=dt, actuator_tau=tau, accel_max=acc)
    rng = np.random.default_rng(1)
    prev = np.zeros((4, 1, 2))
    hit = np.zeros(2, bool)
    for _ in range(200):
        w.step(rng.uniform(-1, 1, (4, 1, 2)))
        jump = np.abs(w.applied - prev)
        assert np.all(jump <= np.array(acc) * dt * (1 + 1e-12))
        hit |= (jump >= np.array(acc) * dt * (1 - 1e-12)).reshape(-1, 2).any(0)
        prev = w.applied.copy()
    assert hit.all()  # the limits did bind


def test_slew_limit_ramp_from_rest():
    w = _world(batch=1, accel_max=(2.0, 1.0), dt=0.05)
    for k in range(1, 30):
        w.step(np.array([[[1.0, 1.0]]]))
        np.testing.assert_allclose(w.applied[0, 0], np.minimum(k * 0.05 * np.array([2.0, 1.0]), 2.0),
                                   rtol=1e-12)


def test_effort_is_the_commands_and_ended_followers_stand_still():
    c = dict(actuator_tau=0.3, effort_weight=0.5)
    w0, w1 = _world(batch=1), _world(batch=1, **c)
    a = np.array([[[0.6, -0.8]]])
    w0.step(a)
    w1.step(a)
    effort = 0.5 * (0.36 + 0.64)
    np.testing.assert_allclose(np.exp(-w1.error / 0.25) - w1.reward, effort, rtol=1e-12)
    w1.alive[:] = False  # as after an ending
    w1.step(a)
    assert np.all(w1.applied == 0) and np.all(w1.actuator == 0)


# ------------------------------------------------------------------ slip
def test_slip_is_multiplicative_gaussian_and_the_robot_moves_on_the_slipped_arc():
    sigma = (0.1, 0.05)
    w = _world(batch=40, slip_std=sigma, dt=0.05)
    cmd = np.array([0.5, 0.3]) * (w.config.v_max, w.config.w_max)
    ratios = []
    for _ in range(100):
        before = w.poses[:, 1].copy()
        w.step(np.full((40, 1, 2), (0.5, 0.3)))
        v, om = w.velocity[:, 1, 0], w.velocity[:, 1, 1]
        np.testing.assert_allclose(w.poses[:, 1], unicycle_step(before, v, om, 0.05), rtol=0, atol=1e-12)
        ratios.append(w.applied[:, 0] / cmd - 1)
    n = np.concatenate(ratios)  # (4000, 2) samples of (n_v, n_w)
    assert np.all(np.abs(n.mean(0)) < 4 * np.array(sigma) / np.sqrt(len(n)))
    np.testing.assert_allclose(n.std(0), sigma, rtol=0.05)
    assert abs(np.corrcoef(n.T)[0, 1]) < 0.1  # v and w slip independently


def test_slip_draws_come_from_their_own_counters():
    """The slip of follower i at step k is the ziggurat normal of counters D_STEP + 4 (k N + i) + m
    (m = 0 for v, 1 for w) of the episode's noise key: so it does not depend on the batch."""
    kw = dict(slip_std=(0.2, 0.3), n_followers=2, formation="chain", noise_std=1.0)
    w = _world(batch=2, **kw)
    for k in range(1, 4):
        w.step(np.full((2, 2, 2), 0.5))
        c = kernel.D_STEP + 4 * (k * 2 + np.arange(2))[None, :, None] + np.arange(2)
        n = noise.normal(w.keys[:, None, None], c)
        want = 0.5 * np.array([w.config.v_max, w.config.w_max]) * (1 + np.array([0.2, 0.3]) * n)
        np.testing.assert_allclose(w.applied, want, rtol=1e-13)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # plain Python: wraps on purpose
def test_the_kernels_ziggurat_equals_the_vectorised_one_and_is_standard_normal():
    from scipy import stats

    scalar, hash64 = kernel.normal, kernel.hash64
    if hasattr(scalar, "py_func"):  # compiled helpers have no CPython wrapper: compile the same source
        import numba

        scalar, hash64 = (numba.njit(error_model="numpy")(f.py_func) for f in (scalar, hash64))
    key = noise.seed_key(7)
    counters = np.arange(3000)
    want = noise.normal(key, counters)
    got = np.array([scalar(np.uint64(hash64(key, int(c)))) for c in counters])
    np.testing.assert_allclose(got, want, rtol=1e-15, atol=0)
    x = noise.normal(noise.seed_key(np.arange(4))[:, None], np.arange(50000))
    assert stats.kstest(x.ravel(), "norm").pvalue > 1e-3
    assert abs(x.mean()) < 0.005 and abs(x.std() - 1) < 0.005
    tail = np.mean(np.abs(x) > 3.6541528853610088)  # beyond the base strip: the tail's own branch
    assert 0 < tail < 1e-3


# ------------------------------------------------------------------ calibration
def test_calibration_draws_lie_within_their_bounds_and_differ_per_follower_and_episode():
    e = 0.2
    kw = dict(calibration_error=e, n_followers=3, formation="chain", xi=0.9, delta=0.2)
    w = _world(batch=50, **kw)
    c = w.config
    cams = [w.true_camera.copy()]
    w.reset(range(50))
    cams.append(w.true_camera.copy())
    nominal = np.array([c.xi, c.zeta, c.delta, c.marker_baseline, c.focal_px])
    for cam in cams:
        rel = cam / nominal
        assert np.all((rel >= 1 - e) & (rel <= 1 + e))
        assert np.all(cam[..., 0] <= 1.0) and np.any(cam[..., 0] == 1.0)  # xi clipped into [0, 1]
        assert np.unique(cam[..., 1]).size == cam[..., 1].size  # every follower its own camera
    assert not np.array_equal(cams[0], cams[1])  # every episode its own draw
    # in a chain follower i looks at follower i - 1's markers: a robot's baseline is its own
    chain = World(make_config(**{**OPEN, **kw}), 1)
    wedge = World(make_config(**{**OPEN, **kw, "formation": "wedge"}), 1)
    for x in (chain, wedge):
        x.seed([0], [3])
        x.reset([0])
    assert np.unique(wedge.true_camera[0, :, 3]).size == 1  # all see the leader's markers
    assert wedge.true_camera[0, 0, 3] == chain.true_camera[0, 0, 3]
    assert np.unique(chain.true_camera[0, :, 3]).size == 3


@pytest.mark.parametrize("xi", [0.0, 0.6, 1.0])
def test_the_true_camera_makes_the_image_and_the_nominal_one_reads_it(xi):
    """Noise-free: the raw image is the true camera's (at its true delta, of the true baseline, read
    with the nominal focal length); position and pose are unwarped with the nominal xi; the ground
    truth (relative state, error) stays that of the nominal geometry."""
    e = 0.3
    kw = dict(calibration_error=e, xi=xi, n_followers=2, formation="chain")
    obs, w = _stream(5, _actions(5, b=4, n=2), sensing="panoramic", **kw)
    c = w.config
    lead, fol = w.poses[:, w.parent_index], w.poses[:, 1:]
    cam = w.true_camera
    xt, zt, dt_, bt, ft = (cam[..., j] for j in range(5))
    world_m = np.stack([lead[..., :2], lead[..., :2] + bt[..., None] * np.stack(
        [np.cos(lead[..., 2]), np.sin(lead[..., 2])], -1)], -2)
    cpos = fol[..., :2] + dt_[..., None] * np.stack([np.cos(fol[..., 2]), np.sin(fol[..., 2])], -1)
    d = world_m - cpos[..., None, :]
    th = fol[..., 2][..., None]
    q = np.stack([np.cos(th) * d[..., 0] + np.sin(th) * d[..., 1], -np.sin(th) * d[..., 0]
                  + np.cos(th) * d[..., 1]], -1)
    raw = np.stack([camera.project_ground(q[b, i], zt[b, i], xt[b, i]) for b in range(4) for i in range(2)])
    raw = raw.reshape(4, 2, 2, 2) * (ft / c.focal_px)[..., None, None]
    np.testing.assert_allclose(w.raw, raw, rtol=0, atol=1e-13)
    np.testing.assert_allclose(obs[-1][..., :4], raw.reshape(4, 2, 4), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(w.relative_state, relative_state(lead, fol, c.delta), atol=1e-12)
    assert np.all(xt <= 1) and np.all(xt >= 0)
    pos, _ = _stream(5, _actions(5, b=4, n=2), sensing="position", **kw)
    np.testing.assert_allclose(pos[-1][..., :2], camera.unwarp_ground(raw[..., 0, :], c.xi), rtol=1e-6,
                               atol=1e-6)


def test_calibration_error_changes_the_image_not_the_config_nor_the_task():
    base = dict(noise_std=0.0, n_followers=2, formation="wedge")
    acts = _actions(10, n=2)
    ref, w0 = _stream(10, acts, **base)
    miscal, w1 = _stream(10, acts, calibration_error=0.1, **base)
    assert w1.config.xi == w0.config.xi and w1.config.delta == w0.config.delta
    assert w1.config.replace(calibration_error=0.0) == w0.config
    np.testing.assert_array_equal(w1.poses, w0.poses)
    np.testing.assert_array_equal(w1.truth, w0.truth)  # relative state, error, reward: the task's
    assert np.all(np.abs(miscal[..., :3] - ref[..., :3]) > 0)


def test_gap_draws_do_not_change_the_existing_streams():
    """Starts, maneuver parameters, noise keys, pixel noise and dropout are those of the nominal
    world with every reality-gap option on (their counters are apart)."""
    kw = dict(maneuver="random", noise_std=1.0, dropout=0.3, n_followers=2, formation="chain")
    gap = dict(latency_steps=2, latency_jitter=1, actuator_tau=0.1, accel_max=3.0, slip_std=0.1,
               calibration_error=0.0)
    w0, w1 = _world(**kw), _world(**kw, **gap)
    for x in ("poses", "params", "keys", "raw", "seen"):
        np.testing.assert_array_equal(getattr(w0, x), getattr(w1, x))
    w0.step(np.zeros((3, 2, 2)))
    w1.step(np.zeros((3, 2, 2)))  # zero commands: no motion to lag or slip
    np.testing.assert_array_equal(w0.seen, w1.seen)
    np.testing.assert_array_equal(w0.raw, w1.raw)
