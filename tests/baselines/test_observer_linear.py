"""Controller 2 (Sec. IV-B): the LQR/Kalman default and the pole-placement alternative, refusals,
state handling, leader models, slow leaders and Sec. V."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

from baselines import ObserverLinearPolicy
from baselines.observer_linear import DEFAULT_OBSERVER_POLES, DEFAULT_POLES, STATE_SIZE
from vfl_env import FollowTheLeaderVectorEnv
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.linearization import zoh_discretize
from vfl_env.sim.maneuvers import Circle, Paper

PLACE = {"method": "place", "observer_method": "place", "leader_model": "decaying"}

ENV_ID = "vfl_env/FollowTheLeader-v1"


def _sorted(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


# ------------------------------------------------------------------------------ designed poles
@pytest.mark.parametrize("dt", [0.01, 0.05])
@pytest.mark.parametrize("delta", [0.2, 0.0, -0.2])
@pytest.mark.parametrize("slot", [(1.5, 1.0), (2.0, -0.5)])
def test_closed_loop_eigenvalues_are_the_designed_poles(slot, delta, dt):
    policy = ObserverLinearPolicy(delta=delta, dt=dt, slots=(slot,), **PLACE)
    d = policy.design(np.array(slot))
    Ad_c, Bd_c = zoh_discretize(d.A[:3, :3], d.B[:3], dt)
    z_k = np.linalg.eigvals(Ad_c - Bd_c @ d.K[:, :3])
    np.testing.assert_allclose(_sorted(np.log(z_k) / dt), _sorted(DEFAULT_POLES), atol=1e-7)
    Ad = scipy.linalg.expm(d.A * dt)
    z_l = np.linalg.eigvals(Ad - d.L @ d.C @ Ad)
    # the 5-state observer placement is conditioned worse than the 3-state gain: scipy 1.17's
    # place_poles lands within ~1e-6 of a pole (measured 8e-7 at dt=0.05), not 1e-7
    np.testing.assert_allclose(_sorted(np.log(z_l) / dt), _sorted(DEFAULT_OBSERVER_POLES), atol=1e-5)
    # the whole sampled loop (plant, hold, gain, observer) is stable, its slowest modes the leader's
    radius = np.abs(np.linalg.eigvals(d.closed_loop(dt))).max()
    assert radius == pytest.approx(np.exp(-dt), abs=1e-9)


@pytest.mark.parametrize("leader_model", ["random_walk", "decaying"])
@pytest.mark.parametrize("use_phi", [True, False])
def test_default_lqr_design_is_stable_with_bounded_gains_for_any_speed_and_dt(leader_model, use_phi):
    for s in (0.2, 0.5, 1.0, 2.0):
        for dt in (0.01, 0.05, 0.1):
            policy = ObserverLinearPolicy(s=s, dt=dt, leader_model=leader_model, use_phi=use_phi,
                                          sensing="pose", slots=((1.5, 1.0), (2.5, -1.5)))
            for slot in ((1.5, 1.0), (2.5, -1.5)):
                d = policy.design(np.array(slot))
                assert d.radius(dt) < 1.0
                # the feedback gains stay bounded as the leader slows down (fixed poles do not)
                assert np.abs(d.K[:, :3]).max() < 12.0
            if leader_model == "decaying":  # the whole loop, leader modes at exp(-dt) included
                assert np.abs(np.linalg.eigvals(d.closed_loop(dt))).max() < 1.0
            else:  # the random-walk leader block is exogenous: eigenvalue exactly 1, not in the loop
                assert np.abs(np.linalg.eigvals(d.closed_loop(dt))).max() == pytest.approx(1.0, abs=1e-9)


def test_fixed_poles_need_a_heading_gain_like_one_over_s():
    gains = {}
    for s in (0.3, 1.0):
        place = ObserverLinearPolicy(s=s, dt=0.05, **PLACE).design(np.array([1.5, 1.0]))
        lqr = ObserverLinearPolicy(s=s, dt=0.05).design(np.array([1.5, 1.0]))
        gains[s] = (np.abs(place.K[1, 2]), np.abs(lqr.K[1, 2]))
    assert gains[0.3][0] > 2.5 * gains[1.0][0]  # fixed poles: |K_w,x3| grows as s falls
    assert gains[0.3][1] < gains[1.0][1]  # the LQR lets the slow direction slow down instead


# ------------------------------------------------------------------------------------ refusals
def test_s_zero_is_refused():
    with pytest.raises(ValueError, match=r"s = 0\.0.*moving leader"):
        ObserverLinearPolicy(s=0.0)
    env = gym.make(ENV_ID, maneuver="straight")
    env_stopped = gym.make(ENV_ID, maneuver=lambda t: (0.0, 0.0))
    ObserverLinearPolicy.from_env(env)
    with pytest.raises(ValueError, match="s = 0.0"):
        ObserverLinearPolicy.from_env(env_stopped)


def test_other_refusals():
    with pytest.raises(ValueError, match="sensing = 'panoramic'"):
        ObserverLinearPolicy.from_env(gym.make(ENV_ID, sensing="panoramic"))
    with pytest.raises(ValueError, match="observer_model"):
        ObserverLinearPolicy(observer_model="kalman")
    with pytest.raises(ValueError, match="poles"):
        ObserverLinearPolicy(method="place", poles=(-1.0, -2.0))
    with pytest.raises(ValueError, match="unstable"):
        ObserverLinearPolicy(method="place", poles=(1.0, -1.5, -2.0))
    with pytest.raises(ValueError, match="dt"):
        ObserverLinearPolicy(dt=0.0)
    with pytest.raises(ValueError, match="leader_model"):
        ObserverLinearPolicy(leader_model="constant")
    with pytest.raises(ValueError, match="feedforward"):
        ObserverLinearPolicy(feedforward=True)
    with pytest.raises(ValueError, match="use_phi"):
        ObserverLinearPolicy(sensing="position", use_phi=True)
    with pytest.raises(ValueError, match="Q must be 3"):
        ObserverLinearPolicy(Q=(1.0, 1.0))
    with pytest.raises(ValueError, match="semi-definite"):
        ObserverLinearPolicy(W=(1.0, 1.0, 1.0, -1.0, 1.0))


def test_from_env_reads_the_config():
    env = gym.make(ENV_ID, delta=0.1, zeta=1.5, dt=0.02, sensing="pose", desired=(1.0, 0.5),
                   maneuver="circle")
    policy = ObserverLinearPolicy.from_env(env)
    p = policy.params
    assert (p.delta, p.zeta, p.dt, p.s, p.sensing, p.slots) == (0.1, 1.5, 0.02, 1.0, "pose", ((1.0, 0.5),))
    assert ObserverLinearPolicy.from_env(env, s=2.0).params.s == 2.0  # options override


# ------------------------------------------------------------------------------- state handling
def test_state_layout_and_episode_start():
    env = gym.make(ENV_ID, sensing="position")
    policy = ObserverLinearPolicy.from_env(env)
    obs, info = env.reset(seed=3)
    action, state = policy.predict(obs)
    assert action.shape == (2,) and state.shape == (STATE_SIZE,)
    np.testing.assert_allclose(state[:5], [obs[0], obs[1], 0.0, 1.0, 0.0], atol=1e-6)
    obs2, *_ = env.step(action)
    _, state2 = policy.predict(obs2, state)
    assert not np.allclose(state2[2:5], [0.0, 1.0, 0.0])  # the observer has moved
    batch = np.stack([obs2, obs2])
    _, states = policy.predict(batch, np.stack([state, state]), episode_start=np.array([False, True]))
    np.testing.assert_allclose(states[0], state2)
    np.testing.assert_allclose(states[1], policy.predict(obs2)[1])  # row 1 re-initialised
    with pytest.raises(ValueError, match="state must have shape"):
        policy.predict(batch, np.zeros((3, STATE_SIZE)))


def test_pose_sensing_without_phi_gives_the_same_run_as_position(make_sec_v_env, rollout):
    runs = []
    for sensing in ("position", "pose"):
        env = make_sec_v_env(dt=0.05, seconds=12.0, sensing=sensing)
        runs.append(rollout(env, ObserverLinearPolicy.from_env(env, use_phi=False)))
    np.testing.assert_allclose(runs[0]["error"], runs[1]["error"], atol=1e-6)


def test_phi_is_used_when_measured():
    env = gym.make(ENV_ID, sensing="pose")
    policy = ObserverLinearPolicy.from_env(env)
    assert policy.use_phi and policy.design(np.array([1.5, 1.0])).C.shape == (3, 5)
    obs, _ = env.reset(seed=1, options={"relative_state": (2.0, 0.5, 0.4)})
    _, state = policy.predict(obs)
    assert state[2] == pytest.approx(obs[2])  # the heading estimate starts at the measured phi
    assert not ObserverLinearPolicy.from_env(gym.make(ENV_ID, sensing="position")).use_phi


# ------------------------------------------------------------------------------------ Sec. V
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_sec_v_converges(dt, make_sec_v_env, rollout):
    env = make_sec_v_env(dt=dt, sensing="position")
    run = rollout(env, ObserverLinearPolicy.from_env(env))
    assert run["end_reason"] == EndReason.TIME_LIMIT and run["t"][-1] == pytest.approx(30.0)
    assert run["error"][-1] < 0.01
    # the estimate has converged to the truth: x3, and the leader's (v, w) = (1, 0)
    np.testing.assert_allclose(run["state"][:3], run["rel"][-1], atol=1e-3)
    np.testing.assert_allclose(run["state"][3:5], [1.0, 0.0], atol=1e-3)
    # the 0.75 m start offset saturates the commands for at most the first second, never later
    saturated = np.any(np.abs(run["velocity"]) >= 2.0 - 1e-9, axis=-1)
    assert not saturated[round(1.0 / dt):].any()


def test_linear_observer_model_also_converges(make_sec_v_env, rollout):
    env = make_sec_v_env(dt=0.05, sensing="position")
    run = rollout(env, ObserverLinearPolicy.from_env(env, observer_model="linear"))
    assert run["error"][-1] < 0.01


def test_observer_refuses_bad_poles_and_non_finite_observations():
    env = gym.make("vfl_env/FollowTheLeader-v1", sensing="position")
    with pytest.raises(ValueError, match="poles"):
        ObserverLinearPolicy.from_env(env, method="place", poles=(-1.0, -1.0, -1.0))
    with pytest.raises(ValueError, match="finite"):
        ObserverLinearPolicy.from_env(env).predict(np.full(4, np.nan))


# ------------------------------------------------------------------------- leader models, slow leaders
def _vector_run(maneuver, noise_std: float, seeds=(0, 1, 2, 3, 4), dt: float = 0.05, seconds: float = 30.0,
                start=None, **options):
    env = FollowTheLeaderVectorEnv(num_envs=len(seeds), maneuver=maneuver, noise_std=noise_std, dt=dt,
                                   max_steps=round(seconds / dt))
    policy = ObserverLinearPolicy.from_env(env, **options)
    obs, info = env.reset(seed=list(seeds), options=None if start is None else {"relative_state": start})
    state, errors, ended = None, [info["formation_error"]], np.zeros(len(seeds), dtype=bool)
    lost = np.zeros(len(seeds), dtype=bool)
    for _ in range(env.config.horizon):
        action, state = policy.predict(obs, state)
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(np.where(ended, np.nan, info["formation_error"]))
        lost |= terminated & ~ended
        ended |= terminated | truncated
    return np.array(errors), lost, state


def test_slow_leader_with_pixel_noise_keeps_sight_and_an_error_like_at_1_m_per_s():
    slow, lost_slow, _ = _vector_run(Paper(speed=0.3), 1.0)
    fast, lost_fast, _ = _vector_run(Paper(speed=1.0), 1.0)
    assert not lost_slow.any() and not lost_fast.any()
    rms_slow = np.sqrt(np.nanmean(slow**2, axis=0)).mean()
    rms_fast = np.sqrt(np.nanmean(fast**2, axis=0)).mean()
    assert rms_slow < 2.0 * rms_fast and rms_slow < 0.06


def test_random_walk_model_has_no_steady_turn_bias_where_the_decaying_one_has():
    circle = Circle(speed=1.0, turn_rate=0.3)
    start = (1.5, 1.0, 0.0)
    walk, _, walk_state = _vector_run(circle, 0.0, seeds=(0,), seconds=40.0, start=start)
    decay, _, decay_state = _vector_run(circle, 0.0, seeds=(0,), seconds=40.0, start=start,
                                        leader_model="decaying")
    old, _, _ = _vector_run(circle, 0.0, seeds=(0,), seconds=40.0, start=start, feedforward="linear",
                            use_phi=False, **PLACE)
    late = slice(-200, None)  # the last 10 s
    assert walk[late].max() < 0.002 and walk_state[0, 4] == pytest.approx(0.3, abs=1e-3)
    assert decay_state[0, 4] < 0.25  # the decaying model underestimates the turn rate ...
    assert decay[late].mean() > 2.0 * walk[late].mean()  # ... and leaves a steady error
    assert old[late].mean() > 0.1  # the paper's design (fixed poles, linear feed-forward): ~0.15 m
