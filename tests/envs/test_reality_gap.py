"""The reality gap in every env kind: off (or zero) is today's env bit for bit; on, the batched kinds
equal the single and PettingZoo kinds step for step; ``true_camera`` in the info."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from vfl_env import FollowTheLeaderEnv, FollowTheLeaderVectorEnv, FormationVectorEnv, formation_v1

ENV_ID = "vfl_env/FollowTheLeader-v1"
KW = {"maneuver": "random", "noise_std": 1.5, "dropout": 0.1, "max_steps": 40,
      "start_spread": (0.8, 0.8, 1.0)}
#: every option on
GAP = {"latency_steps": 2, "latency_jitter": 2, "actuator_tau": (0.15, 0.05), "accel_max": (3.0, 6.0),
       "slip_std": (0.05, 0.1), "calibration_error": 0.1}
#: every option given, at its "off" value
ZERO = {"latency_steps": 0, "latency_jitter": 0, "actuator_tau": 0.0, "accel_max": (0, 0), "slip_std": 0.0,
        "calibration_error": 0.0}


def _bits(x) -> bytes:
    return np.ascontiguousarray(np.asarray(x, dtype=float)).tobytes()


def _run_single(steps=120, **kw):
    env = FollowTheLeaderEnv(**kw)
    rng = np.random.default_rng(0)
    o, info = env.reset(seed=3)
    out = [o, info["follower_pose"]]
    for _ in range(steps):
        o, r, term, trunc, info = env.step(rng.uniform(-1.2, 1.2, 2))
        out += [o, [r, term, trunc], info["follower_pose"], info["follower_velocity"], info["relative_state"],
                [info["formation_error"], info["visible"], info["end_reason"]]]
        if term or trunc:
            o, info = env.reset()
            out.append(o)
    return out, info


def _run_vector(cls, shape, steps=120, **kw):
    env = cls(num_envs=3, **kw)
    rng = np.random.default_rng(1)
    o, info = env.reset(seed=5)
    out = [o]
    for _ in range(steps):
        o, r, term, trunc, info = env.step(rng.uniform(-1.2, 1.2, shape))
        out += [o, r, term, trunc] + [info[k] for k in ("follower_pose", "follower_velocity",
                                                        "relative_state", "formation_error", "visible",
                                                        "end_reason")]
    return out, info


def _run_parallel(steps=120, **kw):
    env = formation_v1.parallel_env(n_followers=3, **kw)
    rng = np.random.default_rng(2)
    obs, infos = env.reset(seed=7)
    out = [obs[a] for a in obs]
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            out += [obs[a] for a in obs]
        obs, r, term, trunc, infos = env.step({a: rng.uniform(-1.2, 1.2, 2) for a in env.agents})
        for a in obs:
            out += [obs[a], [r[a], term[a], trunc[a]], infos[a]["follower_pose"],
                    infos[a]["follower_velocity"]]
    return out, infos


RUNS = {
    "single": _run_single,
    "vector": lambda **kw: _run_vector(FollowTheLeaderVectorEnv, (3, 2), **kw),
    "formation-vector": lambda **kw: _run_vector(FormationVectorEnv, (3, 3, 2), n_followers=3, **kw),
    "parallel": _run_parallel,
}


@pytest.mark.parametrize("kind", sorted(RUNS))
def test_the_options_at_zero_are_todays_env_bit_for_bit(kind):
    """Every option given at 0 reproduces the run with the options absent, bit for bit (obs, rewards,
    endings, poses, velocities), through resets; and no info key is added."""
    absent, info0 = RUNS[kind](**KW)
    zero, info1 = RUNS[kind](**KW, **ZERO)
    assert len(absent) == len(zero)
    for a, b in zip(absent, zero):
        assert _bits(a) == _bits(b)
    first = info0 if kind != "parallel" else next(iter(info0.values()), {})
    assert "true_camera" not in first and "true_camera" not in (
        info1 if kind != "parallel" else next(iter(info1.values()), {}))


@pytest.mark.parametrize("kind", sorted(RUNS))
def test_each_option_changes_the_run(kind):
    absent, _ = RUNS[kind](**KW)
    for key, value in GAP.items():
        on, _ = RUNS[kind](**KW, **{key: value})
        assert any(_bits(a) != _bits(b) for a, b in zip(absent, on)) or len(absent) != len(on), key


def _singles(n, seed, **kw):
    envs = [gym.make(ENV_ID, **kw) for _ in range(n)]
    return envs, [e.reset(seed=seed + i) for i, e in enumerate(envs)]


def test_the_vector_env_equals_single_envs_with_the_gap_on():
    n = 4
    kw = {**KW, **GAP}
    venv = FollowTheLeaderVectorEnv(num_envs=n, **kw)
    obs, info = venv.reset(seed=10)
    envs, outs = _singles(n, 10, **kw)
    for i, (o, inf) in enumerate(outs):
        assert np.array_equal(obs[i], o) and np.array_equal(info["true_camera"][i], inf["true_camera"])
    rng = np.random.default_rng(0)
    done = np.zeros(n, bool)
    resets = 0
    for _ in range(150):
        act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(act)
        for i, e in enumerate(envs):
            if done[i]:
                o, inf = e.reset()
                r, term_i, trunc_i = 0.0, False, False
                resets += 1
            else:
                o, r, term_i, trunc_i, inf = e.step(act[i])
                for key in ("follower_pose", "follower_velocity", "relative_state"):
                    assert np.array_equal(inf[key], info[key][i]), key
            assert np.array_equal(inf["true_camera"], info["true_camera"][i])
            assert np.array_equal(o, obs[i]) and r == rew[i] and term_i == term[i] and trunc_i == trunc[i]
            done[i] = term_i or trunc_i
    assert resets >= n


@pytest.mark.parametrize("formation,n", [("chain", 3), ("wedge", 3), ((-1, 0, 0, 1), 4)])
def test_the_formation_vector_env_equals_parallel_envs_with_the_gap_on(formation, n):
    b = 3
    kw = {**KW, **GAP, "formation": formation}
    venv = FormationVectorEnv(num_envs=b, n_followers=n, **kw)
    pars = [formation_v1.parallel_env(n_followers=n, **kw) for _ in range(b)]
    obs, info = venv.reset(seed=7)
    outs = [p.reset(seed=7 + i) for i, p in enumerate(pars)]

    def same(i, pobs, pinfo, agents):
        for k, a in enumerate(pars[i].possible_agents):
            if a in agents:
                assert np.array_equal(obs[i][k], pobs[a]), (i, a)
                for key in ("follower_pose", "follower_velocity", "relative_state", "true_camera"):
                    assert np.array_equal(info[key][i][k], pinfo[a][key]), (i, a, key)

    for i, (pobs, pinfo) in enumerate(outs):
        same(i, pobs, pinfo, pars[i].possible_agents)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(120):
        act = rng.uniform(-1.2, 1.2, (b, n, 2))
        obs, rew, term, trunc, info = venv.step(act)
        for i, p in enumerate(pars):
            if not p.agents:
                pobs, pinfo = p.reset()
                same(i, pobs, pinfo, p.possible_agents)
                resets += 1
                continue
            live = list(p.agents)
            pobs, prew, pterm, ptrunc, pinfo = p.step({a: act[i, k] for k, a in enumerate(p.possible_agents)
                                                       if a in live})
            same(i, pobs, pinfo, live)
            for k, a in enumerate(p.possible_agents):
                assert rew[i, k] == prew.get(a, 0.0) and term[i, k] == pterm.get(a, False)
                assert trunc[i, k] == ptrunc.get(a, False)
    assert resets >= b


def test_the_single_env_equals_the_parallel_env_of_one_follower_with_the_gap_on():
    kw = {**KW, **GAP}
    env, par = FollowTheLeaderEnv(**kw), formation_v1.parallel_env(n_followers=1, **kw)
    o, info = env.reset(seed=4)
    po, pinfo = par.reset(seed=4)
    rng = np.random.default_rng(3)
    for _ in range(100):
        assert np.array_equal(o, po["follower_0"])
        assert np.array_equal(info["true_camera"], pinfo["follower_0"]["true_camera"])
        a = rng.uniform(-1, 1, 2)
        o, r, term, trunc, info = env.step(a)
        po, pr, pte, ptr, pinfo = par.step({"follower_0": a})
        assert r == pr["follower_0"] and term == pte["follower_0"] and trunc == ptr["follower_0"]
        if term or trunc:
            o, info = env.reset()
            po, pinfo = par.reset()


def test_true_camera_is_in_the_info_as_numbers_and_the_config_stays_nominal(make_env):
    env = make_env(calibration_error=0.1, xi=0.8)
    _, info = env.reset(seed=0)
    cam = info["true_camera"]
    assert cam.dtype == np.float64 and cam.shape == (5,)
    nominal = env.unwrapped.config
    assert (nominal.xi, nominal.zeta, nominal.delta, nominal.marker_baseline, nominal.focal_px) == (
        0.8, 1.0, 0.2, 0.3, 200.0)
    assert np.all(np.abs(cam / [0.8, 1.0, 0.2, 0.3, 200.0] - 1) <= 0.1)
    *_, info2 = env.step(np.zeros(2))
    assert np.array_equal(info2["true_camera"], cam)  # one camera per episode
    cam[:] = 0  # a fresh array each step
    assert not np.array_equal(env.unwrapped.world.true_camera[0, 0], cam)
    _, info3 = env.reset()
    assert not np.array_equal(info3["true_camera"], info2["true_camera"])
    vinfo = FormationVectorEnv(num_envs=2, n_followers=3, calibration_error=0.1).reset(seed=0)[1]
    assert vinfo["true_camera"].shape == (2, 3, 5) and vinfo["_true_camera"].all()


def test_gymnasium_check_env_passes_with_the_gap_on():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID, **GAP, noise_std=1.0).unwrapped)


@pytest.mark.filterwarnings("ignore:reset option")
def test_pettingzoo_checks_pass_with_the_gap_on():
    parallel_api_test(formation_v1.parallel_env(n_followers=3, **GAP), num_cycles=50)
    api_test(formation_v1.env(n_followers=3, **GAP), num_cycles=50)
    parallel_seed_test(lambda: formation_v1.parallel_env(n_followers=3, **GAP, noise_std=1.0))
