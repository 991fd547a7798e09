"""The batched baselines equal the per-row (pre-vectorisation) algorithm bit for bit.

The reference here is the algorithm as it was before ``predict`` was vectorised (one design lookup per
distinct slot per call, ``augmented_step`` for the observer's prediction, ``z*`` per call for
controller 1), kept in this file; it is run row by row, and so is ``predict`` itself on 1-row batches,
over a real rollout of several ``FollowTheLeaderVectorEnv`` with different slots, autoresets and
extra episode starts, noise and dropout.
"""

from __future__ import annotations

import weakref

import numpy as np
import pytest

from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy
from baselines.common import Batch
from baselines.observer_linear import STATE_SIZE
from vfl_env import FollowTheLeaderVectorEnv
from vfl_env.sim.actions import action_to_velocity, velocity_to_action
from vfl_env.sim.kinematics import wrap_angle
from vfl_env.sim.linearization import (
    augmented_step,
    discrete_observer_gain,
    discrete_state_feedback_gain,
    equilibrium,
    linearize,
    steady_formation,
    zoh_discretize,
)
from vfl_env.sim.navigation import navigation_gradient
from vfl_env.sim.separation_bearing import linearizing_input, separation_bearing

#: four groups of rows, each a vector env with its own slot and leader
GROUPS = (((1.5, 1.0), "paper"), ((1.0, -1.0), "circle"), ((2.5, 1.5), "weave"), ((2.0, -0.5), "random"))


# ----------------------------------------------------------------------- the reference algorithm
def reference_design(policy: ObserverLinearPolicy, x_star: np.ndarray) -> dict[str, np.ndarray]:
    """The design at ``x_star`` computed from scratch, as ``ObserverLinearPolicy.design`` did."""
    p = policy.params
    key = np.array([round(float(x_star[0]), 9), round(float(x_star[1]), 9)])
    A, B, C = linearize(key, p.s, p.delta, policy.leader_model, measure_phi=policy.use_phi)
    K = discrete_state_feedback_gain(A, B, p.dt, policy.method, poles=policy.poles, Q=policy.Q, R=policy.R,
                                     feedforward=policy.feedforward == "linear")
    L = discrete_observer_gain(A, C, p.dt, policy.observer_method, poles=policy.observer_poles,
                               W=policy.W, V=policy.V)
    xa_star, u_star = equilibrium(key, p.s, p.delta)
    Ad, Bd = zoh_discretize(A, B, p.dt)
    return {"xa_star": xa_star, "u_star": u_star, "K": K, "L": L, "Ad": Ad, "Bd": Bd, "A": A, "B": B, "C": C}


#: each policy's reference designs, computed from scratch once per slot
_REFERENCE_DESIGNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def reference_observer(policy: ObserverLinearPolicy, obs: np.ndarray, state, episode_start):
    """``ObserverLinearPolicy.predict`` as it was before it was vectorised."""
    p = policy.params
    batch = Batch(obs, policy.layout.size)
    rows, fresh = batch.state_rows(state, STATE_SIZE)
    fresh = fresh | batch.start_rows(episode_start)
    obs = batch.obs
    y = policy.measurement(obs)
    x_star = p.zeta * policy.layout.take(obs, "p1_star", "p2_star")
    slots, row_of = np.unique(np.round(x_star, 9), axis=0, return_inverse=True)
    known = _REFERENCE_DESIGNS.setdefault(policy, {})
    for slot in map(tuple, slots):
        if slot not in known:
            known[slot] = reference_design(policy, np.array(slot))
    designs = [known[tuple(slot)] for slot in slots]
    g = {name: np.stack([d[name] for d in designs])[row_of.ravel()]
         for name in ("xa_star", "u_star", "K", "L", "Ad", "Bd")}
    xa, u_prev = rows[:, :5].copy(), rows[:, 5:7]
    if policy.observer_model == "nonlinear":
        pred = augmented_step(xa, u_prev, p.s, p.delta, p.dt, substeps=1, leader_model=policy.leader_model)
    else:
        dev = xa - g["xa_star"]
        pred = g["xa_star"] + np.einsum("bij,bj->bi", g["Ad"], dev) + np.einsum(
            "bij,bj->bi", g["Bd"], u_prev - g["u_star"])
    innovation = y - pred[:, : y.shape[-1]]
    if policy.use_phi:
        innovation[:, 2] = wrap_angle(innovation[:, 2])
    est = pred + np.einsum("bij,bj->bi", g["L"], innovation)
    est = np.where(fresh[:, None], policy.initial_estimate(y), est)
    est[:, 2] = wrap_angle(est[:, 2])
    dev = est - g["xa_star"]
    if policy.feedforward == "exact":
        x3_ss, u_ss = steady_formation(g["xa_star"][:, :2], est[:, 3], est[:, 4], p.delta)
        dev[:, 2] = wrap_angle(est[:, 2] - x3_ss)
        u = u_ss - np.einsum("bij,bj->bi", g["K"][:, :, :3], dev[:, :3])
    else:
        dev[:, 2] = wrap_angle(dev[:, 2])
        u = g["u_star"] - np.einsum("bij,bj->bi", g["K"], dev)
    action = velocity_to_action(u, p.v_max, p.w_max)
    applied = action_to_velocity(action, p.v_max, p.w_max)
    return batch.out(action), batch.out(np.concatenate([est, applied], axis=-1))


def reference_fl(policy: FeedbackLinearizationPolicy, obs: np.ndarray, state, episode_start):
    """``FeedbackLinearizationPolicy.predict`` as it was before it was vectorised."""
    p = policy.params
    batch = Batch(obs, policy.layout.size)
    obs = batch.obs
    x = policy.layout.take(obs, "p1", "p2", "phi")
    x[:, :2] *= p.zeta
    z = separation_bearing(x)[:, :2]
    lo, hi = p.zeta * p.r_min, p.zeta * p.r_max
    margin = 1e-6 * (hi - lo)
    z[:, 0] = np.clip(z[:, 0], lo + margin, hi - margin)
    x_star = np.zeros((obs.shape[0], 3))
    x_star[:, :2] = p.zeta * policy.layout.take(obs, "p1_star", "p2_star")
    z_star = separation_bearing(x_star)[:, :2]
    grad = navigation_gradient(z, z_star, lo, hi, policy.k1, policy.k2)
    u_tilde = -np.einsum("ij,bj->bi", policy.gain, grad)
    if policy.feedforward == "full":
        d = policy.layout.take(obs, "v_leader", "w_leader")
    elif policy.feedforward == "speed":
        d = np.broadcast_to(np.array([p.s, 0.0]), u_tilde.shape)
    else:
        d = None
    u = linearizing_input(x, u_tilde, d, p.delta)
    return batch.out(velocity_to_action(u, p.v_max, p.w_max)), state


def test_designs_are_the_reference_designs_and_shared_read_only():
    policy = ObserverLinearPolicy(sensing="pose", slots=tuple(slot for slot, _ in GROUPS))
    for slot, _ in GROUPS:
        d = policy.design(np.asarray(slot) * policy.params.zeta)
        for name, value in reference_design(policy, np.asarray(slot) * policy.params.zeta).items():
            np.testing.assert_array_equal(getattr(d, name), value, err_msg=name)
        assert not d.K.flags.writeable
    # a second policy with the same parameters gets the same design objects (computed once)
    other = ObserverLinearPolicy(sensing="pose", slots=((1.5, 1.0),))
    assert other.design(np.array([1.5, 1.0])) is policy.design(np.array([1.5, 1.0]))
    # other parameters, another design
    assert ObserverLinearPolicy(sensing="pose", Q=(1.0, 1.0, 1.0)).design(np.array([1.5, 1.0])) is not \
        policy.design(np.array([1.5, 1.0]))


# ------------------------------------------------------------------------- batched == row by row
def _groups(dt: float, sensing: str, leader_velocity: str = "hidden") -> list[FollowTheLeaderVectorEnv]:
    return [FollowTheLeaderVectorEnv(num_envs=16, desired=slot, maneuver=maneuver, dt=dt, sensing=sensing,
                                     leader_velocity=leader_velocity, noise_std=1.0, dropout=0.05,
                                     max_steps=45 + 10 * i)
            for i, (slot, maneuver) in enumerate(GROUPS)]


POLICIES = {
    "observer": (ObserverLinearPolicy, "pose", "hidden", {}),
    "observer-position": (ObserverLinearPolicy, "position", "hidden", {}),
    "observer-linear": (ObserverLinearPolicy, "pose", "hidden",
                        {"observer_model": "linear", "leader_model": "decaying", "feedforward": "linear"}),
    "observer-place": (ObserverLinearPolicy, "position", "hidden",
                       {"method": "place", "observer_method": "place", "feedforward": "none",
                        "leader_model": "decaying"}),
    "fl-speed": (FeedbackLinearizationPolicy, "pose", "hidden", {"feedforward": "speed"}),
    "fl-full": (FeedbackLinearizationPolicy, "pose", "known", {"feedforward": "full"}),
    "fl-none": (FeedbackLinearizationPolicy, "pose", "hidden", {"feedforward": "none"}),
}


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_batched_predict_equals_the_per_row_reference(name):
    cls, sensing, leader_velocity, options = POLICIES[name]
    dt = 0.0625 if name in ("observer-position", "observer-place", "fl-speed") else 0.05
    # every row's own chain of 1-row calls for the shipped defaults, every 8th row (all 4 slots) else
    stride = 1 if name in ("observer", "fl-speed") else 8
    envs = _groups(dt, sensing, leader_velocity)
    policy = cls.from_env(envs[0], **options)  # one instance: the slots are read from the observation
    reference = reference_observer if cls is ObserverLinearPolicy else reference_fl
    n = sum(env.num_envs for env in envs)
    rng = np.random.default_rng(3)
    obs = np.concatenate([env.reset(seed=list(range(100 * i, 100 * i + env.num_envs)))[0]
                          for i, env in enumerate(envs)])
    start = np.ones(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    state = ref_state = None
    row_states: list = [None] * n
    starts = 0
    checked = 0
    for k in range(200):
        extra = rng.random(n) < 0.02  # episode starts a caller may signal at any step
        start = start | extra
        starts += int(start.sum())
        action, state = policy.predict(obs, state, episode_start=start)
        before = ref_state
        ref_action, ref_state = reference(policy, obs, before, start)
        np.testing.assert_array_equal(action, ref_action)
        if state is not None:
            np.testing.assert_array_equal(state, ref_state)
        for i in range(0, n, stride):  # the per-row calls, on 1-row batches
            row = slice(i, i + 1)
            row_action, row_states[i] = policy.predict(obs[row], row_states[i], episode_start=start[row])
            np.testing.assert_array_equal(row_action[0], action[i])
            if state is not None:
                np.testing.assert_array_equal(row_states[i][0], state[i])
            checked += 1
        if k % 8 == 0:  # and the reference itself row by row on some rows
            for i in range(0, n, 9):
                row = slice(i, i + 1)
                single = None if before is None else before[row]
                ref_row, _ = reference(policy, obs[row], single, start[row])
                np.testing.assert_array_equal(ref_row[0], action[i])
        out, sl = [], 0
        for env in envs:
            step = env.step(action[sl : sl + env.num_envs])
            out.append(step)
            sl += env.num_envs
        obs = np.concatenate([o[0] for o in out])
        # NEXT_STEP autoreset: a row that ended in the last step starts its next episode in this one
        start, done = done, np.concatenate([o[2] | o[3] for o in out])
    assert checked == 200 * len(range(0, n, stride)) and starts > 2 * n  # every row started several episodes
    if cls is ObserverLinearPolicy:
        assert np.unique(np.round(state[:, :2], 1), axis=0).shape[0] > 4  # the rows really differ


def test_a_slot_change_between_calls_is_seen():
    # the per-row gains (and controller 1's z*) are reused while the rows' slots stay the same, and
    # redone when one changes
    policy = ObserverLinearPolicy(sensing="position", slots=((1.5, 1.0), (1.0, -1.0)))
    obs = np.array([[1.4, 0.9, 1.5, 1.0], [1.1, -0.9, 1.5, 1.0]])
    moved = obs.copy()
    moved[1, 2:] = (1.0, -1.0)
    _, state = policy.predict(obs)
    for o in (obs, moved, moved, obs):
        expected = reference_observer(policy, o, state, None)
        action, state = policy.predict(o, state)
        np.testing.assert_array_equal(action, expected[0])
        np.testing.assert_array_equal(state, expected[1])
    fl = FeedbackLinearizationPolicy()
    pose = np.array([[1.4, 0.9, 0.1, 1.5, 1.0], [1.1, -0.9, 0.0, 1.5, 1.0]])
    pose_moved = pose.copy()
    pose_moved[1, 3:] = (1.0, -1.0)
    for o in (pose, pose_moved, pose_moved, pose):
        np.testing.assert_array_equal(fl.predict(o)[0], reference_fl(fl, o, None, None)[0])
    assert not np.array_equal(fl.predict(pose)[0], fl.predict(pose_moved)[0])
