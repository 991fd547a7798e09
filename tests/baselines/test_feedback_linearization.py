"""Controller 1 (Sec. IV-A): refusals, the linearised output dynamics, and Sec. V."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines import FeedbackLinearizationPolicy
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.navigation import navigation_gradient
from vfl_env.sim.separation_bearing import separation_bearing

ENV_ID = "vfl_env/FollowTheLeader-v1"


# ------------------------------------------------------------------------------------ refusals
@pytest.mark.parametrize("feedforward", ["full", "speed", "none"])
def test_delta_zero_is_refused(feedforward):
    with pytest.raises(ValueError, match=r"delta = 0\.0.*delta != 0"):
        FeedbackLinearizationPolicy(delta=0.0, feedforward=feedforward, leader_velocity="known")


@pytest.mark.parametrize("delta, s", [(-0.2, 1.0), (0.2, -1.0), (0.2, 0.0)])
def test_delta_times_s_must_be_positive(delta, s):
    with pytest.raises(ValueError, match=rf"delta = {delta}, s = {s}.*delta \* s > 0"):
        FeedbackLinearizationPolicy(delta=delta, s=s)


def test_from_env_names_delta_and_s():
    env = gym.make(ENV_ID, delta=-0.2)
    with pytest.raises(ValueError, match="delta = -0.2, s = 1.0"):
        FeedbackLinearizationPolicy.from_env(env)
    env = gym.make(ENV_ID, maneuver="straight", delta=0.0)
    with pytest.raises(ValueError, match="delta = 0.0"):
        FeedbackLinearizationPolicy.from_env(env)


def test_full_feedforward_needs_known_leader_velocity():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="leader_velocity = 'hidden'.*known"):
        FeedbackLinearizationPolicy.from_env(env, feedforward="full")
    FeedbackLinearizationPolicy.from_env(gym.make(ENV_ID, leader_velocity="known"), feedforward="full")


@pytest.mark.parametrize("sensing", ["position", "panoramic"])
def test_needs_pose_sensing(sensing):
    with pytest.raises(ValueError, match=f"sensing = '{sensing}'.*pose"):
        FeedbackLinearizationPolicy.from_env(gym.make(ENV_ID, sensing=sensing))


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="feedforward"):
        FeedbackLinearizationPolicy(feedforward="partial")
    with pytest.raises(ValueError, match="gain"):
        FeedbackLinearizationPolicy(gain=-1.0)
    with pytest.raises(ValueError, match="k1"):
        FeedbackLinearizationPolicy(k1=0.0)
    with pytest.raises(ValueError, match="observation must have shape"):
        FeedbackLinearizationPolicy().predict(np.zeros(3))


def test_bad_observations_and_states_are_refused_per_call():
    # the law checks its batch once per call (the vfl_env.sim functions it calls do not)
    policy = FeedbackLinearizationPolicy()
    good = np.array([[1.4, 0.9, 0.1, 1.5, 1.0]])
    policy.predict(good)
    with pytest.raises(ValueError, match="observation must be finite"):
        policy.predict(np.array([[np.nan, 0.9, 0.1, 1.5, 1.0]]))
    with pytest.raises(ValueError, match="x1\\^2 \\+ x2\\^2 must be > 0"):  # leader at the camera
        policy.predict(np.array([[0.0, 0.0, 0.1, 1.5, 1.0], good[0]]))
    with pytest.raises(ValueError, match="z_star.*not strictly inside"):  # a slot outside the annulus
        policy.predict(np.array([good[0], [1.4, 0.9, 0.1, 0.1, 0.0]]))
    policy.predict(good)  # and a good batch after the refusals
    compensating = FeedbackLinearizationPolicy(latency_steps=2)
    _, state = compensating.predict(good, episode_start=np.array([True]))
    state[0, 1] = np.inf
    with pytest.raises(ValueError, match="state must be finite"):
        compensating.predict(good, state)


# ----------------------------------------------------------------------------- the control law
@pytest.mark.parametrize("zeta", [1.0, 2.0])
def test_full_feedforward_linearises_the_output(zeta):
    """One short env step: (r, psi)' = -K grad phi (eqs. 22-23), in image-plane units * zeta."""
    dt = 1e-4
    env = gym.make(ENV_ID, dt=dt, zeta=zeta, leader_velocity="known", maneuver="circle",
                   v_max=20.0, w_max=20.0)  # no saturation: the law is applied exactly
    policy = FeedbackLinearizationPolicy.from_env(env, feedforward="full")
    cfg = env.unwrapped.config
    obs, info = env.reset(seed=0, options={"relative_state": (zeta * 1.55, zeta * 0.97, 0.02)})
    z0 = separation_bearing(info["relative_state"])[:2]
    z_star = separation_bearing(np.array([zeta * 1.5, zeta * 1.0, 0.0]))[:2]
    action, _ = policy.predict(obs)
    assert np.all(np.abs(action) < 1.0)
    _, _, _, _, info = env.step(action)
    rate = (separation_bearing(info["relative_state"])[:2] - z0) / dt
    expected = -3.0 * navigation_gradient(z0, z_star, zeta * cfg.r_min, zeta * cfg.r_max, 2.0, 1.0)
    np.testing.assert_allclose(rate, expected, atol=2e-3 * (1 + np.abs(expected).max()))


def test_predict_shapes_and_stateless():
    env = gym.make(ENV_ID)
    policy = FeedbackLinearizationPolicy.from_env(env)
    obs, _ = env.reset(seed=1)
    action, state = policy.predict(obs, state="untouched")
    assert action.shape == (2,) and action.dtype == np.float32 and state == "untouched"
    batch, _ = policy.predict(np.stack([obs, obs, obs]))
    assert batch.shape == (3, 2)
    np.testing.assert_array_equal(batch[1], action)
    out, _ = policy.predict({"a": obs, "b": obs})
    np.testing.assert_array_equal(out["b"], action)


def test_slot_is_read_from_the_observation():
    env = gym.make(ENV_ID, desired=(1.2, -0.5))
    policy = FeedbackLinearizationPolicy.from_env(gym.make(ENV_ID))  # configured for another slot
    obs, _ = env.reset(seed=0, options={"relative_state": (1.2, -0.5, 0.0)})
    obs = obs.copy()
    obs[-2:] = (1.2, -0.5)
    velocity = policy.velocity(obs[None])[0]
    np.testing.assert_allclose(velocity, [1.0, 0.0], atol=1e-5)  # at the slot: v_f = s, w_f = 0


# ------------------------------------------------------------------------------------ Sec. V
@pytest.mark.parametrize("feedforward", ["full", "speed"])
def test_sec_v_converges(feedforward, make_sec_v_env, rollout):
    env = make_sec_v_env(sensing="pose", leader_velocity="known" if feedforward == "full" else "hidden")
    run = rollout(env, FeedbackLinearizationPolicy.from_env(env, feedforward=feedforward))
    assert run["end_reason"] == EndReason.TIME_LIMIT and run["t"][-1] == pytest.approx(30.0)
    assert run["error"][-1] < 0.01
    # separation and bearing are back at their set points too, and x3 at 0
    z, z_star = separation_bearing(run["rel"][-1]), separation_bearing(np.array([1.5, 1.0, 0.0]))
    np.testing.assert_allclose(z, z_star, atol=1e-4)


def test_sec_v_without_feedforward_is_bounded_not_convergent(make_sec_v_env, rollout):
    """The LFS variant (eq. 24) only promises a bound: measure it."""
    env = make_sec_v_env(sensing="pose")
    run = rollout(env, FeedbackLinearizationPolicy.from_env(env, feedforward="none"))
    assert run["end_reason"] == EndReason.TIME_LIMIT  # neither collision nor loss of sight
    late = run["t"] >= 5.0
    assert run["error"][late].max() < 0.7  # bounded through the turn ...
    assert 0.1 < run["error"][-1] < 0.4  # ... and an offset remains: it does not converge
    sep = np.hypot(run["rel"][:, 0], run["rel"][:, 1])
    assert sep.min() > 0.5 and sep.max() < 4.0


def test_sec_v_at_dt_005(make_sec_v_env, rollout):
    env = make_sec_v_env(dt=0.05, sensing="pose")
    run = rollout(env, FeedbackLinearizationPolicy.from_env(env, feedforward="speed"))
    assert run["error"][-1] < 0.01
