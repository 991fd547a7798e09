"""Both baselines on every env kind: the vector env, PettingZoo, SB3's evaluate_policy, the CLI specs."""

from __future__ import annotations

import doctest
import importlib

import gymnasium as gym
import numpy as np
import pytest

import baselines
from agents.policies import POLICY_SPECS, make_policy
from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy
from vfl_env import formation_v1

ENV_ID = "vfl_env/FollowTheLeader-v1"
BUILDERS = {
    "fl-speed": lambda env: FeedbackLinearizationPolicy.from_env(env, feedforward="speed"),
    "observer": lambda env: ObserverLinearPolicy.from_env(env),
}


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_vector_env_batched_predict_equals_single_envs(name):
    """B envs through one batched predict give B single-env trajectories (same seeds)."""
    n, steps, kw = 3, 120, {"maneuver": "paper", "dt": 0.05, "sensing": "pose"}
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    policy = BUILDERS[name](venv)
    obs, _ = venv.reset(seed=7)
    state, starts, errors = None, np.ones(n, dtype=bool), []
    for _ in range(steps):
        action, state = policy.predict(obs, state, episode_start=starts)
        assert action.shape == (n, 2)
        obs, _, terminated, truncated, info = venv.step(action)
        starts = terminated | truncated
        errors.append(info["formation_error"])
    errors = np.array(errors)
    for i in range(n):
        env = gym.make(ENV_ID, **kw)
        single = BUILDERS[name](env)
        o, _ = env.reset(seed=7 + i)
        s, e = None, []
        for _ in range(steps):
            a, s = single.predict(o, s)
            o, _, _, _, inf = env.step(a)
            e.append(inf["formation_error"])
        np.testing.assert_allclose(errors[:, i], e, atol=1e-6)
    assert np.all(errors[-1] < 0.05)  # the random starts are caught up within 6 s


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_pettingzoo_chain_of_three_shares_one_policy(name):
    env = formation_v1.parallel_env(n_followers=3, formation="chain", maneuver="paper", dt=0.05,
                                    sensing="pose", desired=((1.5, 1.0), (1.5, -1.0), (1.2, 0.8)))
    policy = BUILDERS[name](env)
    observations, _ = env.reset(seed=0)
    state, first = None, True
    while env.agents:
        actions, state = policy.predict(observations, state, episode_start=first)
        first = False
        assert set(actions) == set(env.agents)
        observations, _, terminations, truncations, infos = env.step(actions)
        assert not any(terminations.values()), infos
    errors = {a: info["formation_error"] for a, info in infos.items()}
    assert len(errors) == 3 and max(errors.values()) < 0.01, errors


def test_pettingzoo_agents_may_leave_the_state_dict():
    env = formation_v1.parallel_env(n_followers=2, maneuver="straight", sensing="position", dt=0.05)
    policy = ObserverLinearPolicy.from_env(env)
    obs, _ = env.reset(seed=0)
    _, state = policy.predict(obs)
    assert set(state) == {"follower_0", "follower_1"}
    only = {"follower_1": obs["follower_1"]}
    action, state1 = policy.predict(only, state)
    assert set(action) == set(state1) == {"follower_1"}
    again = policy.predict(only, {"follower_1": state["follower_1"]})[1]
    np.testing.assert_allclose(state1["follower_1"], again["follower_1"])


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_sb3_evaluate_policy(name):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(ENV_ID, maneuver="paper", dt=0.05, max_steps=100, sensing="pose"))
    policy = BUILDERS[name](env)
    mean, std = evaluate_policy(policy, env, n_eval_episodes=2, deterministic=True)
    assert 0.0 < mean <= 100.0 and np.isfinite(std)
    # better than the random floor
    rand, _ = evaluate_policy(make_policy("random", env), env, n_eval_episodes=2)
    assert mean > rand


def test_config_is_found_through_an_sb3_vec_env():
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(ENV_ID, n_envs=2, env_kwargs={"dt": 0.02, "delta": 0.3})
    assert ObserverLinearPolicy.from_env(venv).params.delta == 0.3
    with pytest.raises(ValueError, match="not a vfl_env environment"):
        ObserverLinearPolicy.from_env(gym.make("CartPole-v1"))


@pytest.mark.parametrize("spec", ["fl-full", "fl-speed", "fl-none", "observer", "random"])
def test_make_policy_specs(spec):
    assert spec in POLICY_SPECS
    env = gym.make(ENV_ID, sensing="pose", leader_velocity="known")
    policy = make_policy(spec, env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)


def test_make_policy_refusals():
    with pytest.raises(ValueError, match="leader_velocity"):
        make_policy("fl-full", gym.make(ENV_ID))
    with pytest.raises(ValueError, match="policy must be one of"):
        make_policy("pid", gym.make(ENV_ID))


@pytest.mark.parametrize("module", ["baselines", "agents.benchmark.metrics"])
def test_doctests(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_baselines_import_only_vfl_env_sim():
    import ast
    import pathlib

    for path in pathlib.Path(baselines.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            for name in names:
                top = name.split(".")[0]
                assert top not in {"gymnasium", "pettingzoo", "stable_baselines3", "agents", "torch"}, (
                    path, name)
                if top == "vfl_env":
                    assert name.startswith("vfl_env.sim"), (path, name)
