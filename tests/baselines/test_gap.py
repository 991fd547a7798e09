"""The baselines under the reality gap: latency and actuator lag compensation (issue 19).

Known answers on the linear sampled model (the compensated loop has exactly the designed modes where
the nominal controller's loop is unstable), the loop matrix checked against the implementation, the
nominal options changing nothing, refusals, and closed-loop rollouts of a real vector env whose
observations are delayed and whose actions go through a first-order lag in this file (the env's own
``latency_steps`` / ``actuator_tau`` semantics, emulated: the frame of step ``max(k - L, 0)``, and
``a[k] = e^(-dt/tau) a[k-1] + (1 - e^(-dt/tau)) u[k]`` from rest), and, once the env has them, with
the env's own options.
"""

from __future__ import annotations

import numpy as np
import pytest

import vfl_env
from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy
from baselines.common import Actuator
from baselines.observer_linear import lag_coefficients
from vfl_env import FollowTheLeaderVectorEnv
from vfl_env.sim.actions import action_to_velocity
from vfl_env.sim.linearization import zoh_discretize

SLOT = np.array([1.5, 1.0])
DT = 0.05


def _sorted(z):
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((np.round(z.imag, 9), np.round(z.real, 9)))]


def _radius(M):
    return float(np.abs(np.linalg.eigvals(M)).max())


def _designed_modes(policy, slot=SLOT):
    """The regulated block's and the observer error's eigenvalues of the design at ``slot``."""
    d = policy.design(slot)
    if d.regulated is None:
        Ad_c, Bd_c = zoh_discretize(d.A[:3, :3], d.B[:3], DT)
        regulated = np.linalg.eigvals(Ad_c - Bd_c @ d.K[:, :3])
    else:
        regulated = np.linalg.eigvals(d.regulated)
    return np.r_[regulated, np.linalg.eigvals(d.Ad - d.L @ d.C @ d.Ad)]


# ------------------------------------------------------------------------------- nominal = today
def test_zero_gap_options_are_the_nominal_controller_exactly():
    env = FollowTheLeaderVectorEnv(num_envs=6, maneuver="paper", sensing="pose", noise_std=1.0, max_steps=80)
    pairs = [(ObserverLinearPolicy.from_env(env),
              ObserverLinearPolicy.from_env(env, latency_steps=0, actuator_tau=0.0, accel_max=(0.0, 0.0))),
             (ObserverLinearPolicy.from_env(env), ObserverLinearPolicy.from_env(env, compensate=True)),
             (FeedbackLinearizationPolicy.from_env(env),
              FeedbackLinearizationPolicy.from_env(env, latency_steps=0, actuator_tau=0.0)),
             (FeedbackLinearizationPolicy.from_env(env),
              FeedbackLinearizationPolicy.from_env(env, compensate=True))]
    assert not any(zero.gap.active for _, zero in pairs)
    for name in ("K", "L", "Ad", "Bd"):  # the design is the nominal one: lag-free LQR, no Km
        np.testing.assert_array_equal(getattr(pairs[0][0].design(SLOT), name),
                                      getattr(pairs[0][1].design(SLOT), name))
    assert pairs[0][1].design(SLOT).Km is None and pairs[0][1].state_size == 7
    obs, _ = env.reset(seed=list(range(6)))
    states = [[None, None] for _ in pairs]
    for _ in range(100):
        actions = []
        for (nominal, zero), st in zip(pairs, states):
            a, st[0] = nominal.predict(obs, st[0])
            b, st[1] = zero.predict(obs, st[1])
            np.testing.assert_array_equal(a, b)
            if st[0] is not None:
                np.testing.assert_array_equal(st[0], st[1])
            actions.append(a)
        obs, *_ = env.step(actions[0])


def test_a_vanishing_lag_gives_the_nominal_gains():
    # tau -> 0: e^(-dt/tau) -> 0, the lag states drop out of the augmented LQR
    for ff in ("exact", "linear"):
        tiny = ObserverLinearPolicy(dt=DT, sensing="pose", actuator_tau=1e-6, feedforward=ff).design(SLOT)
        ref = ObserverLinearPolicy(dt=DT, sensing="pose", feedforward=ff).design(SLOT)
        np.testing.assert_allclose(tiny.K, ref.K, atol=1e-9)
        np.testing.assert_allclose(tiny.Km, 0.0, atol=1e-12)
        np.testing.assert_array_equal(tiny.L, ref.L)  # the observer is designed without the gap


def test_lag_coefficients_are_the_exact_zero_order_hold_of_the_lag():
    lag, gain = lag_coefficients(0.05, (0.2, 0.0))
    assert lag[0] == pytest.approx(np.exp(-0.25), rel=1e-15) and gain[0] == pytest.approx(1 - np.exp(-0.25))
    assert (lag[1], gain[1]) == (0.0, 1.0)
    # the actuator model from rest under a constant command: a[k] = (1 - e^(-k dt / tau)) u
    act = Actuator(0.05, (0.2, 0.1))
    a = np.zeros((1, 2))
    for k in range(1, 30):
        a = act.apply(a, np.array([[1.0, -2.0]]))
        np.testing.assert_allclose(a[0], [1 - np.exp(-k * 0.25), -2 * (1 - np.exp(-k * 0.5))], rtol=1e-12)
    slew = Actuator(0.05, 0.0, (1.0, 4.0))  # |a[k] - a[k-1]| <= a_max dt
    np.testing.assert_allclose(slew.apply(np.zeros((1, 2)), np.array([[1.0, 1.0]])), [[0.05, 0.2]])


# ------------------------------------------------------------------- the linear sampled model
def test_nominal_loop_without_the_gap_has_the_designed_modes():
    policy = ObserverLinearPolicy(dt=DT, sensing="pose")
    ev = np.linalg.eigvals(policy.sampled_loop(SLOT))
    np.testing.assert_allclose(_sorted(ev[np.abs(ev) > 0.05]), _sorted(_designed_modes(policy)), atol=1e-9)


GAPS = [(3, (0.0, 0.0)), (0, (0.3, 0.3)), (2, (0.2, 0.2)), (4, (0.3, 0.1))]


@pytest.mark.parametrize("feedforward", ["exact", "linear"])
@pytest.mark.parametrize("latency, tau", GAPS)
def test_compensated_loop_has_the_designed_modes_where_the_nominal_one_is_unstable(latency, tau, feedforward):
    nominal = ObserverLinearPolicy(dt=DT, sensing="pose", feedforward=feedforward)
    comp = ObserverLinearPolicy(dt=DT, sensing="pose", feedforward=feedforward, latency_steps=latency,
                                actuator_tau=tau)
    plant = nominal.sampled_loop(SLOT, latency, tau)  # today's gains on the delayed, lagged plant
    loop = comp.sampled_loop(SLOT)
    # plant (x~_c, a~, L delayed x~_c), then the controller's state (without the step counter)
    assert plant.shape[0] == 5 + 3 * latency + 7
    assert loop.shape[0] == 5 + 3 * latency + comp.state_size - (1 if latency else 0)
    assert _radius(plant) > 1.0  # unstable
    # the compensated loop: the designed modes (regulated block with the lag, observer), the lag's
    # own modes (the controller's copy of the actuator against the plant's), and the rest at 0
    lag, _ = lag_coefficients(DT, tau)
    expected = np.r_[_designed_modes(comp), lag[lag > 0]]
    ev = np.linalg.eigvals(loop)
    # (the zeros are a nilpotent block: its computed eigenvalues scatter around 0 by eps^(1/size))
    np.testing.assert_allclose(_sorted(ev[np.abs(ev) > 0.05]), _sorted(expected), atol=1e-7)
    assert _radius(loop) < 1.0 and _radius(loop) == pytest.approx(comp.design(SLOT).radius(DT), abs=1e-9)
    # the delay alone is compensated with today's gains, exactly
    if tau == (0.0, 0.0):
        np.testing.assert_array_equal(comp.design(SLOT).K, nominal.design(SLOT).K)


def test_the_nominal_loop_degrades_with_latency_and_lag_and_the_compensated_one_does_not():
    nominal = ObserverLinearPolicy(dt=DT, sensing="pose")
    radii = [_radius(nominal.sampled_loop(SLOT, latency, 0.0)) for latency in range(5)]
    assert all(np.diff(radii) > 0) and radii[2] < 1.0 < radii[3]
    lags = [_radius(nominal.sampled_loop(SLOT, 0, tau)) for tau in (0.0, 0.1, 0.2, 0.3)]
    assert all(np.diff(lags) > 0) and lags[-1] > 1.0
    for latency in range(5):
        for tau in (0.0, 0.1, 0.2, 0.3):
            comp = ObserverLinearPolicy(dt=DT, sensing="pose", latency_steps=latency, actuator_tau=tau)
            assert _radius(comp.sampled_loop(SLOT)) == pytest.approx(radii[0], abs=1e-6)


def _linear_plant_run(policy, latency, tau, steps=70, switch=12):
    """The policy (linear observer model, linear feed-forward) on the linear sampled plant with the
    delay and lag; returns the loop state vectors (as ``sampled_loop`` orders them) from step
    ``switch`` on, assembled from the plant and the policy's ``state``."""
    d = policy.design(SLOT)
    Ad_c, Bd_c = d.Ad[:3, :3], d.Bd[:3]
    x_star, u_star, xa_star = np.r_[SLOT, 0.0], d.u_star, d.xa_star
    act = Actuator(DT, tau)
    x = x_star + np.array([0.02, -0.015, 0.01])
    applied = np.zeros(2) + u_star  # at the nominal velocity (deviation 0) at the start
    past = [x.copy()]
    state, vectors = None, []
    for k in range(steps):
        seen = past[max(len(past) - 1 - latency, 0)]
        obs = np.r_[seen[:2] / policy.params.zeta, seen[2], SLOT / policy.params.zeta][None]
        if k >= switch:
            buf = [past[-1 - i] - x_star for i in range(1, latency + 1)]
            row = state[0]
            if policy.gap.active:
                ctrl = [row[:5] - xa_star, row[5:7] - u_star]
                if policy.gap.latency_steps:
                    ctrl += [row[7:12] - xa_star, row[12:-1] - np.tile(u_star, policy.gap.latency_steps)]
            else:
                ctrl = [row[:5] - xa_star, row[5:7] - u_star]
            vectors.append(np.concatenate([x - x_star, applied - u_star] + buf + ctrl))
        action, state = policy.predict(obs, state, episode_start=np.array([k == 0]))
        command = action_to_velocity(action[0], policy.params.v_max, policy.params.w_max)
        applied = act.apply(applied[None], command[None])[0]
        x = x_star + Ad_c @ (x - x_star) + Bd_c @ (applied - u_star)
        past.append(x.copy())
    return np.array(vectors)


@pytest.mark.parametrize("compensated, latency, tau", [(True, 2, (0.2, 0.1)), (True, 0, (0.2, 0.0)),
                                                     (False, 1, (0.1, 0.05))])
def test_sampled_loop_is_the_implemented_controller(compensated, latency, tau):
    # (the nominal controller on a gap where its loop is still stable, so that nothing saturates)
    options = {"observer_model": "linear", "feedforward": "linear", "sensing": "pose", "dt": DT}
    if compensated:
        options.update(latency_steps=latency, actuator_tau=tau)
    policy = ObserverLinearPolicy(**options)
    vectors = _linear_plant_run(policy, latency, tau)
    M = policy.sampled_loop(SLOT, latency, tau)
    predicted = [vectors[0]]
    for _ in range(len(vectors) - 1):
        predicted.append(M @ predicted[-1])
    # float32 actions (about 1e-7 per step) are the only difference
    scale = np.abs(vectors).max()
    assert scale > 1e-3
    np.testing.assert_allclose(np.array(predicted), vectors, atol=2e-4 * scale)


# ------------------------------------------------------------------------------ state handling
def test_compensating_state_layout_episode_start_and_batching():
    env = FollowTheLeaderVectorEnv(num_envs=5, maneuver="weave", sensing="pose", noise_std=1.0, max_steps=40)
    lat = 3
    policies = [ObserverLinearPolicy.from_env(env, latency_steps=lat, actuator_tau=(0.2, 0.1), accel_max=3.0),
                ObserverLinearPolicy.from_env(env, actuator_tau=0.2, observer_model="linear"),
                FeedbackLinearizationPolicy.from_env(env, latency_steps=lat, actuator_tau=(0.2, 0.1)),
                FeedbackLinearizationPolicy.from_env(env, actuator_tau=0.2)]
    assert [p.state_size for p in policies] == [13 + 2 * lat, 7, 2 * lat + 1, 2]
    rng = np.random.default_rng(0)
    for policy in policies:
        obs, _ = env.reset(seed=list(range(5)))
        state, rows = None, [None] * 5
        done = start = np.ones(5, dtype=bool)
        for _ in range(90):
            start = start | (rng.random(5) < 0.05)
            action, state = policy.predict(obs, state, episode_start=start)
            assert state.shape == (5, policy.state_size)
            for i in range(5):  # batched == 1-row batches, bit for bit
                a, rows[i] = policy.predict(obs[i], rows[i], episode_start=bool(start[i]))
                np.testing.assert_array_equal(a, action[i])
                np.testing.assert_array_equal(rows[i], state[i])
            if lat and policy.gap.latency_steps:  # the steps predicted ahead count up to L, from 0 at a start
                assert np.all(state[start, -1] == 0) and np.all(state[:, -1] <= lat)
            obs, _, terminated, truncated, _ = env.step(action)
            start, done = done, terminated | truncated
        assert np.any(state[:, -1] == lat) if policy.gap.latency_steps else True
    with pytest.raises(ValueError, match="state must have shape"):
        policies[0].predict(obs, np.zeros((5, 7)))
    with pytest.raises(ValueError, match="use predict"):
        policies[0].step(obs, np.zeros((5, 7)), np.ones(5, dtype=bool))


def test_bad_gap_options_are_refused():
    for cls in (ObserverLinearPolicy, FeedbackLinearizationPolicy):
        for bad in (-1, 1.5, True, "2", None):
            with pytest.raises(ValueError, match="latency_steps must be an integer >= 0"):
                cls(latency_steps=bad)
        for name in ("actuator_tau", "accel_max"):
            for bad in (-0.1, (0.1, np.nan), (0.1, 0.2, 0.3), "x", (0.1, -1.0), np.inf):
                with pytest.raises(ValueError, match=f"{name} must be one finite number >= 0 or two"):
                    cls(**{name: bad})
        with pytest.raises(ValueError, match="compensate must be True or False"):
            cls.from_env(FollowTheLeaderVectorEnv(num_envs=1), compensate="yes")
    with pytest.raises(ValueError, match="method = 'place'"):
        ObserverLinearPolicy(method="place", actuator_tau=0.2)
    ObserverLinearPolicy(method="place", latency_steps=2)  # the delay alone keeps the placed poles


# ------------------------------------------------------------- closed loop, env with the gap emulated
class EmulatedGap:
    """A ``FollowTheLeaderVectorEnv`` (NEXT_STEP autoreset) whose camera part of the observation is
    the frame of step ``max(k - L, 0)`` of the episode and whose follower applies the lagged
    command, from rest at every reset: the env options ``latency_steps``, ``actuator_tau``."""

    def __init__(self, env: FollowTheLeaderVectorEnv, latency: int, tau):
        c = env.config
        self.env, self.latency = env, latency
        self.actuator = Actuator(c.dt, tau)
        self.scale = np.array([c.v_max, c.w_max])
        self.camera = {"pose": 3, "position": 2}[c.sensing]

    def _delayed(self, obs):
        out = obs.copy()
        for i, frames in enumerate(self.frames):
            out[i, : self.camera] = frames[max(len(frames) - 1 - self.latency, 0)][: self.camera]
        return out

    def reset(self, seed):
        obs, info = self.env.reset(seed=seed)
        self.frames = [[row.copy()] for row in obs]
        self.applied = np.zeros((obs.shape[0], 2))
        self.done = np.zeros(obs.shape[0], dtype=bool)
        return self._delayed(obs), info

    def step(self, action):
        restart = self.done  # these rows are reset by this step (NEXT_STEP: their action is ignored)
        command = action_to_velocity(action, *self.scale)
        self.applied = self.actuator.apply(self.applied, command)
        self.applied[restart] = 0.0  # and the follower starts its next episode at rest
        action = (self.applied / self.scale).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(action)
        for i, row in enumerate(obs):
            if restart[i]:
                self.frames[i] = []
            self.frames[i].append(row.copy())
        self.done = terminated | truncated
        return self._delayed(obs), reward, terminated, truncated, info


def _score(policy, latency, tau, maneuver="paper", noise_std=0.0, seeds=range(6), steps=400,
           env_options=None):
    """Mean RMS image error from step 100 of the episodes that kept sight (inf if none did), and
    the number that lost it."""
    env = FollowTheLeaderVectorEnv(num_envs=len(seeds), maneuver=maneuver, noise_std=noise_std,
                                   sensing="pose", dt=DT, max_steps=steps, **(env_options or {}))
    world = env if env_options else EmulatedGap(env, latency, tau)
    obs, info = world.reset(seed=list(seeds))
    state, errors = None, []
    ended = lost = np.zeros(len(seeds), dtype=bool)
    for k in range(steps):
        action, state = policy.predict(obs, state, episode_start=np.full(len(seeds), k == 0))
        obs, _, terminated, truncated, info = world.step(action)
        errors.append(np.where(ended, np.nan, info["formation_error"]))
        lost = lost | (terminated & ~ended)
        ended = ended | terminated | truncated
    errors = np.array(errors)[100:]
    if lost.all():
        return float("inf"), int(lost.sum())
    rms = np.sqrt(np.nanmean(errors[:, ~lost] ** 2, axis=0))
    return float(rms.mean()), int(lost.sum())


def _env(**config):
    return FollowTheLeaderVectorEnv(num_envs=1, sensing="pose", dt=DT, **config)


@pytest.mark.parametrize("latency, tau", [(4, (0.0, 0.0)), (2, (0.2, 0.2))])
def test_compensated_observer_keeps_the_slot_where_the_nominal_one_loses_sight(latency, tau):
    nominal = ObserverLinearPolicy.from_env(_env())
    comp = ObserverLinearPolicy.from_env(_env(), latency_steps=latency, actuator_tau=tau)
    rms_nominal, lost_nominal = _score(nominal, latency, tau)
    rms_comp, lost_comp = _score(comp, latency, tau)
    rms_free, _ = _score(nominal, 0, 0.0)
    assert lost_nominal >= 3 and lost_comp == 0
    assert rms_comp < 2.0 * rms_free  # close to the nominal controller without the gap


def test_compensated_observer_with_noise_and_a_milder_gap_is_better():
    for latency, tau in ((2, (0.0, 0.0)), (0, (0.2, 0.2))):
        nominal = ObserverLinearPolicy.from_env(_env())
        comp = ObserverLinearPolicy.from_env(_env(), latency_steps=latency, actuator_tau=tau)
        rms_nominal, lost_nominal = _score(nominal, latency, tau, maneuver="weave", noise_std=1.0)
        rms_comp, lost_comp = _score(comp, latency, tau, maneuver="weave", noise_std=1.0)
        assert lost_comp == 0 and rms_comp < rms_nominal


@pytest.mark.parametrize("latency, tau", [(4, (0.0, 0.0)), (4, (0.3, 0.3))])
def test_compensated_feedback_linearization_holds_its_nominal_error(latency, tau):
    nominal = FeedbackLinearizationPolicy.from_env(_env())
    comp = FeedbackLinearizationPolicy.from_env(_env(), latency_steps=latency, actuator_tau=tau)
    rms_free, _ = _score(nominal, 0, 0.0)
    rms_nominal, _ = _score(nominal, latency, tau)
    rms_comp, lost_comp = _score(comp, latency, tau)
    assert lost_comp == 0 and rms_comp < 1.1 * rms_free < 0.5 * rms_nominal


# ----------------------------------------------------------- the env's own options (once they exist)
def _env_has_gap_options() -> bool:
    try:
        vfl_env.make_config(latency_steps=1, actuator_tau=(0.2, 0.2))
    except (TypeError, ValueError):
        return False
    return True


@pytest.mark.skipif(not _env_has_gap_options(),
                    reason="vfl_env.make_config(latency_steps=1) is refused: the env has no reality-gap "
                           "options yet (issue 19); unskip once they are merged")
@pytest.mark.parametrize("latency, tau", [(4, (0.0, 0.0)), (2, (0.2, 0.2))])
def test_compensated_observer_in_the_env_with_latency_and_lag(latency, tau):
    gap = {"latency_steps": latency, "actuator_tau": tau}
    nominal = ObserverLinearPolicy.from_env(_env(**gap))
    comp = ObserverLinearPolicy.from_env(_env(**gap), compensate=True)
    assert comp.gap.latency_steps == latency and comp.gap.actuator.tau == tau and not nominal.gap.active
    rms_nominal, lost_nominal = _score(nominal, latency, tau, env_options=gap)
    rms_comp, lost_comp = _score(comp, latency, tau, env_options=gap)
    rms_free, _ = _score(nominal, 0, 0.0)
    assert lost_comp == 0 and rms_comp < 2.0 * rms_free
    assert lost_nominal >= 3 or rms_nominal > 2.0 * rms_comp
    fl = FeedbackLinearizationPolicy.from_env(_env(**gap), compensate=True)
    rms_fl, lost_fl = _score(fl, latency, tau, env_options=gap)
    assert lost_fl == 0 and rms_fl < 1.1 * _score(FeedbackLinearizationPolicy.from_env(_env()), 0, 0.0)[0]
