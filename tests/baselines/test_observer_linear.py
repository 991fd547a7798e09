"""Controller 2 (Sec. IV-B): designed poles, refusals, state handling, and Sec. V."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

from baselines import ObserverLinearPolicy
from baselines.observer_linear import DEFAULT_OBSERVER_POLES, DEFAULT_POLES, STATE_SIZE
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.linearization import zoh_discretize

ENV_ID = "vfl_env/FollowTheLeader-v0"


def _sorted(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real))]


# ------------------------------------------------------------------------------ designed poles
@pytest.mark.parametrize("dt", [0.01, 0.05])
@pytest.mark.parametrize("delta", [0.2, 0.0, -0.2])
@pytest.mark.parametrize("slot", [(1.5, 1.0), (2.0, -0.5)])
def test_closed_loop_eigenvalues_are_the_designed_poles(slot, delta, dt):
    policy = ObserverLinearPolicy(delta=delta, dt=dt, slots=(slot,))
    d = policy.design(np.array(slot))
    Ad_c, Bd_c = zoh_discretize(d.A[:3, :3], d.B[:3], dt)
    z_k = np.linalg.eigvals(Ad_c - Bd_c @ d.K[:, :3])
    np.testing.assert_allclose(_sorted(np.log(z_k) / dt), _sorted(DEFAULT_POLES), atol=1e-7)
    Ad = scipy.linalg.expm(d.A * dt)
    z_l = np.linalg.eigvals(Ad - d.L @ d.C @ Ad)
    np.testing.assert_allclose(_sorted(np.log(z_l) / dt), _sorted(DEFAULT_OBSERVER_POLES), atol=1e-7)
    # the whole sampled loop (plant, hold, gain, observer) is stable, its slowest modes the leader's
    radius = np.abs(np.linalg.eigvals(d.closed_loop(dt))).max()
    assert radius == pytest.approx(np.exp(-dt), abs=1e-9)


def test_lqr_lqe_designs_are_stable():
    policy = ObserverLinearPolicy(method="lqr", observer_method="lqe", dt=0.05)
    d = policy.design(np.array([1.5, 1.0]))
    assert np.abs(np.linalg.eigvals(d.closed_loop(0.05))).max() < 1.0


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
        ObserverLinearPolicy(poles=(-1.0, -2.0))
    with pytest.raises(ValueError, match="unstable"):
        ObserverLinearPolicy(poles=(1.0, -1.5, -2.0))
    with pytest.raises(ValueError, match="dt"):
        ObserverLinearPolicy(dt=0.0)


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


def test_pose_sensing_gives_the_same_run_as_position(make_sec_v_env, rollout):
    runs = []
    for sensing in ("position", "pose"):
        env = make_sec_v_env(dt=0.05, seconds=12.0, sensing=sensing)
        runs.append(rollout(env, ObserverLinearPolicy.from_env(env)))
    np.testing.assert_allclose(runs[0]["error"], runs[1]["error"], atol=1e-6)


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
    assert np.abs(run["velocity"]).max() < 2.0  # no saturation with the default poles


def test_linear_observer_model_also_converges(make_sec_v_env, rollout):
    env = make_sec_v_env(dt=0.05, sensing="position")
    run = rollout(env, ObserverLinearPolicy.from_env(env, observer_model="linear"))
    assert run["error"][-1] < 0.01


def test_observer_refuses_bad_poles_and_non_finite_observations():
    env = gym.make("vfl_env/FollowTheLeader-v0", sensing="position")
    with pytest.raises(ValueError, match="poles"):
        ObserverLinearPolicy.from_env(env, poles=(-1.0, -1.0, -1.0))
    with pytest.raises(ValueError, match="finite"):
        ObserverLinearPolicy.from_env(env).predict(np.full(4, np.nan))
