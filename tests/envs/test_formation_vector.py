"""FormationVectorEnv: copy i equals formation_v1.parallel_env reset with seed + i, step for step."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from vfl_env import FormationVectorEnv, formation_v1

# noisy, with dropout and wide starts; one follower (with a subtree in chain and the parent list) backs
# away from its parent, so that followers end at different times, before their copy does
KW = {"maneuver": "random", "noise_std": 1.5, "dropout": 0.1, "max_steps": 40,
      "start_spread": (0.8, 0.8, 1.0)}
FORMATIONS = [("chain", 3, 1), ("wedge", 3, 2), ((-1, 0, 0, 1), 4, 1)]
TRUTH = ("leader_pose", "follower_pose", "leader_velocity", "follower_velocity", "relative_state",
         "formation_error", "visible", "end_reason")


def _pair(b, n, formation, seed, autoreset_mode=AutoresetMode.NEXT_STEP, **kw):
    venv = FormationVectorEnv(num_envs=b, n_followers=n, formation=formation, autoreset_mode=autoreset_mode,
                              **{**KW, **kw})
    pars = [formation_v1.parallel_env(n_followers=n, formation=formation, **{**KW, **kw}) for _ in range(b)]
    obs, info = venv.reset(seed=seed)
    for i, p in enumerate(pars):
        _assert_copy_equals(p, p.reset(seed=seed + i), obs, info, i)
    return venv, pars


def _assert_copy_equals(par, par_out, obs, info, i, agents=None):
    """Copy i of the batched (obs, info) equals the ParallelEnv's (obs, info) dicts."""
    pobs, pinfo = par_out[0], par_out[-1]
    for k, a in enumerate(par.possible_agents):
        if agents is not None and a not in agents:
            continue
        assert np.array_equal(obs[i][k], pobs[a]), (i, a)
        for key in TRUTH:
            assert np.array_equal(np.asarray(info[key][i][k]), np.asarray(pinfo[a][key])), (i, a, key)


def _actions(rng, b, n, runaway=None):
    act = rng.uniform(-1.2, 1.2, (b, n, 2)).astype(np.float32)
    if runaway is not None:
        act[:, runaway, 0] = -1.0
    return act


@pytest.mark.parametrize("formation,n,runaway", FORMATIONS)
def test_next_step_copies_equal_parallel_envs(formation, n, runaway):
    b = 3
    venv, pars = _pair(b, n, formation, seed=7)
    rng = np.random.default_rng(0)
    resets = early = 0
    for _ in range(150):
        act = _actions(rng, b, n, runaway)
        obs, rew, term, trunc, info = venv.step(act)
        assert np.array_equal(info["agent_mask"], venv.agent_mask)
        for i, p in enumerate(pars):
            if not p.agents:  # this copy ended last step: NEXT_STEP restarts it and ignores its actions
                _assert_copy_equals(p, p.reset(), obs, info, i)
                assert not rew[i].any() and not term[i].any() and not trunc[i].any()
                assert venv.agent_mask[i].all()
                resets += 1
                continue
            live = list(p.agents)
            out = p.step({a: act[i, k] for k, a in enumerate(p.possible_agents) if a in live})
            _assert_copy_equals(p, out, obs, info, i, agents=live)
            prew, pterm, ptrunc = out[1:4]
            for k, a in enumerate(p.possible_agents):
                assert rew[i, k] == prew.get(a, 0.0)
                assert term[i, k] == pterm.get(a, False) and trunc[i, k] == ptrunc.get(a, False)
                assert venv.agent_mask[i, k] == (a in p.agents)
            early += bool(p.agents) and len(p.agents) < len(live)
    assert resets >= b and early > 0  # every copy restarted; some follower ended before its copy did


@pytest.mark.parametrize("formation,n,runaway", FORMATIONS[:2])
def test_same_step_copies_equal_parallel_envs_with_final_obs(formation, n, runaway):
    b = 3
    venv, pars = _pair(b, n, formation, seed=11, autoreset_mode=AutoresetMode.SAME_STEP)
    rng = np.random.default_rng(1)
    finals = early = 0
    for _ in range(100):
        act = _actions(rng, b, n, runaway)
        obs, rew, term, trunc, info = venv.step(act)
        for i, p in enumerate(pars):
            live = list(p.agents)
            out = p.step({a: act[i, k] for k, a in enumerate(p.possible_agents) if a in live})
            for k, a in enumerate(p.possible_agents):
                assert rew[i, k] == out[1].get(a, 0.0) and term[i, k] == out[2].get(a, False)
                assert trunc[i, k] == out[3].get(a, False)
            if p.agents:
                assert "_final_obs" not in info or not info["_final_obs"][i]
                early += len(p.agents) < len(live)
                _assert_copy_equals(p, out, obs, info, i, agents=live)
                continue
            finals += 1
            assert info["_final_obs"][i] and info["final_obs"][i].shape == obs.shape[1:]
            _assert_copy_equals(p, out, info["final_obs"], info["final_info"], i, agents=live)
            _assert_copy_equals(p, p.reset(), obs, info, i)  # already the next episode
            assert venv.agent_mask[i].all()
    assert finals >= b and early > 0


def test_reset_mask_resets_only_the_masked_copies():
    b, n = 3, 3
    venv, pars = _pair(b, n, "chain", seed=3, r_max=40.0, max_steps=1000)
    rng = np.random.default_rng(2)
    for t in range(12):
        if t == 5:
            mask = np.array([True, False, True])
            obs, info = venv.reset(options={"reset_mask": mask})
            for i in np.flatnonzero(mask):
                _assert_copy_equals(pars[i], pars[i].reset(), obs, info, i)
            continue
        act = _actions(rng, b, n)
        obs, *_, info = venv.step(act)
        for i, p in enumerate(pars):
            _assert_copy_equals(p, p.step({a: act[i, k] for k, a in enumerate(p.possible_agents)}),
                                obs, info, i)
    assert venv.world.steps.tolist() == [6, 11, 6]


def test_shapes_dtypes_and_spaces():
    env = FormationVectorEnv(num_envs=4, n_followers=2, sensing="panoramic", leader_velocity="known")
    obs, info = env.reset(seed=0)
    d = len(env.observation_names)
    assert d == 8 and env.single_observation_space.shape == (d,) and env.single_action_space.shape == (2,)
    assert env.observation_space.shape == (4, 2, d) and env.action_space.shape == (4, 2, 2)
    assert obs.shape == (4, 2, d) and obs.dtype == np.float32 and env.observation_space.contains(obs)
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    assert rew.shape == term.shape == trunc.shape == (4, 2) and rew.dtype == np.float64
    assert term.dtype == trunc.dtype == np.bool_
    assert info["relative_state"].shape == (4, 2, 3) and info["_relative_state"].shape == (4,)
    assert info["agent_mask"].dtype == np.bool_ and info["agent_mask"].all()
    obs2, *_ = env.step(env.action_space.sample())
    assert obs2 is not obs and not np.shares_memory(obs, obs2)


def test_max_cycles_truncates_like_the_parallel_env():
    env = FormationVectorEnv(num_envs=2, n_followers=2, max_cycles=5, maneuver="straight")
    env.reset(seed=0, options={"relative_state": (1.5, 1.0, 0.0)})
    hold = np.tile(np.array([0.5, 0.0], np.float32), (2, 2, 1))
    for _ in range(4):
        _, _, term, trunc, _ = env.step(hold)
        assert not trunc.any() and env.agent_mask.all()
    _, _, term, trunc, _ = env.step(hold)
    assert trunc.all() and not term.any() and not env.agent_mask.any()
    gym_env = FormationVectorEnv(num_envs=1, n_followers=2, max_episode_steps=3)
    assert gym_env.max_cycles == 3 and gym_env.config.max_steps == 3


def test_a_parent_lost_ends_the_subtree_and_the_rest_stand_still():
    start = {"relative_state": [(1.5, 1.0, 0.0), (0.6, 0.0, 0.0), (1.5, 1.0, 0.0)]}
    env = FormationVectorEnv(num_envs=2, n_followers=3, formation="chain")
    par = formation_v1.parallel_env(n_followers=3, formation="chain")
    env.reset(seed=0, options=start)
    par.reset(seed=0, options=start)
    act = np.tile(np.array([0.5, 0.0], np.float32), (2, 3, 1))
    act[:, 1] = (1.0, 0.0)  # follower_1 drives into follower_0
    for _ in range(20):
        _, rew, term, _, info = env.step(act)
        *_, pinfo = par.step({a: act[0, k] for k, a in enumerate(par.agents)})
        if term.any():
            break
    assert term[:, 1:].all() and not term[:, 0].any()
    assert pinfo["follower_1"]["end_reason"] == info["end_reason"][0, 1]  # collision
    assert pinfo["follower_2"]["end_reason"] == info["end_reason"][0, 2]  # parent_lost
    assert info["end_reason"][0, 1] != info["end_reason"][0, 2]
    assert env.agent_mask.tolist() == [[True, False, False]] * 2 and par.agents == ["follower_0"]
    pose = info["follower_pose"][:, 1:].copy()
    _, rew, term, trunc, info = env.step(act)
    assert np.array_equal(info["follower_pose"][:, 1:], pose)  # ended followers stand still
    assert not rew[:, 1:].any() and not term[:, 1:].any() and not trunc[:, 1:].any()


def test_seed_lists_and_fresh_seeds():
    env = FormationVectorEnv(num_envs=2, n_followers=2)
    a, _ = env.reset(seed=[5, 6])
    b, _ = env.reset(seed=5)
    assert np.array_equal(a, b)
    c, _ = env.reset(seed=[6, None])
    assert np.array_equal(c[0], b[1])


def test_bad_input():
    with pytest.raises(ValueError, match="num_envs"):
        FormationVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="n_followers"):
        FormationVectorEnv(num_envs=2, n_followers=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        FormationVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="max_cycles"):
        FormationVectorEnv(num_envs=2, max_cycles=0)
    with pytest.raises(ValueError, match="render_env_index"):
        FormationVectorEnv(num_envs=2, render_env_index=2)
    with pytest.raises(ValueError, match="render_agent"):
        FormationVectorEnv(num_envs=2, n_followers=2, render_agent=2)
    with pytest.raises(ValueError, match="cycle"):
        FormationVectorEnv(num_envs=2, n_followers=2, formation=[1, 0])
    env = FormationVectorEnv(num_envs=2, n_followers=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 3, 2\), got shape \(2, 2\)"):
        env.step(np.zeros((2, 2), np.float32))
    bad = np.zeros((2, 3, 2))
    bad[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="actions must be finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ValueError, match="reset_mask"):
        env.reset(options={"reset_mask": np.zeros(2, bool)})
    with pytest.raises(ValueError, match="seed list"):
        env.reset(seed=[1, 2, 3])


def test_render_copy_zero_is_the_parallel_envs_frame():
    pytest.importorskip("PIL")
    env = FormationVectorEnv(num_envs=2, n_followers=2, render_mode="rgb_array", render_agent=1,
                             render_env_index=0)
    par = formation_v1.parallel_env(n_followers=2, render_mode="rgb_array")
    par.render_agent = 1
    env.reset(seed=4)
    par.reset(seed=4)
    act = np.full((2, 2, 2), 0.3, np.float32)
    env.step(act)
    par.step({a: act[0, k] for k, a in enumerate(par.possible_agents)})
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert np.array_equal(frame, par.render())
    env.render_env_index = None
    assert len(env.render()) == 2
    env.close()
