"""RecurrentPPO (``vfl train --algo ppo_lstm``): trains, saves, loads without SB3, and acts as
sb3-contrib's own ``predict`` does, its LSTM state carried per row and reset at an episode's start."""

import numpy as np
import pytest

from agents.policies.sb3 import NumpyActor, SB3Policy
from agents.training.train import main

pytest.importorskip("sb3_contrib")

#: a RecurrentPPO run small enough for a test: two rollouts of 2 envs x 64 steps
TINY_LSTM = {"n_steps": 64, "batch_size": 64, "n_epochs": 2}


@pytest.fixture(name="lstm_run", scope="module")
def lstm_run_fixture(tmp_path_factory, tiny_args):
    save = tmp_path_factory.mktemp("lstm")
    summary = main(tiny_args(save, algo="ppo_lstm", overrides=dict(TINY_LSTM)))
    return save, summary


def test_a_recurrent_run_saves_and_loads_from_its_files(lstm_run):
    save, summary = lstm_run
    assert summary["algo"] == "ppo_lstm" and summary["history"] == 1
    policy = SB3Policy.load(save)
    assert policy.loaded_by == "files" and policy.lstm_size == 64
    assert type(policy.model).__name__ == "RecurrentPPO"
    fresh = NumpyActor.of(policy.model)  # the reader's arrays are the loaded model's, bit for bit
    assert all(np.array_equal(a, b) for a, b in zip(policy.actor.lstm, fresh.lstm))
    for (kind_a, a), (kind_b, b) in zip(policy.actor.steps, fresh.steps, strict=True):
        assert kind_a == kind_b and (a is None or all(np.array_equal(x, y) for x, y in zip(a, b)))


def test_actions_are_recurrent_ppo_predict_with_resets(lstm_run):
    """30 steps of 5 rows, some restarting mid-way: the numpy pass gives sb3-contrib's actions (to
    float32 rounding), and a restarted row acts as a fresh one."""
    policy = SB3Policy.load(lstm_run[0])
    model, norm = policy.model, policy.normalizer
    rng = np.random.default_rng(0)
    n, state, lstm = 5, None, None
    start = np.ones(n, dtype=bool)
    restarted = 0
    for _ in range(30):
        obs = rng.normal(size=(n, policy.obs_dim)).astype(np.float32)
        action, state = policy.predict(obs, state, start)
        # sb3-contrib on the same input: features, history of 1 (the observation, the last action)
        history = state[:, : policy._history.dim]
        expected, lstm = model.predict(norm.normalize_obs(history).astype(np.float32), state=lstm,
                                       episode_start=start, deterministic=True)
        np.testing.assert_allclose(action, expected, rtol=0, atol=2e-6)
        if start.any() and not start.all():  # a restarted row acts as a row whose state is None
            rows = np.flatnonzero(start)
            alone, _ = policy.predict(obs[rows], None)
            np.testing.assert_array_equal(alone, action[rows])
            restarted += 1
        start = rng.random(n) < 0.15
    assert restarted > 0


def test_a_row_acts_the_same_alone_as_in_a_batch(lstm_run):
    policy = SB3Policy.load(lstm_run[0])
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(7, policy.obs_dim)).astype(np.float32)
    batch, state = policy.predict(obs, None)
    more, _ = policy.predict(obs, state, np.zeros(7, dtype=bool))
    for row in range(7):
        alone, one = policy.predict(obs[row], None)
        np.testing.assert_array_equal(alone, batch[row])
        again, _ = policy.predict(obs[row], one, False)
        np.testing.assert_array_equal(again, more[row])


def test_the_benchmark_runs_a_recurrent_follower(lstm_run):
    from agents.benchmark.harness import run

    bench = run([f"sb3:{lstm_run[0]}"], ["paper"], seeds=[0, 1], noise_levels=[0.0], max_steps=30,
                slots=[(1.0, -1.0)], progress=False)
    assert all(np.isfinite(r["rms"]) for r in bench.records)


def test_without_sb3_contrib_the_algorithm_is_refused_by_name(tmp_path, tiny_args, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "sb3_contrib", None)
    with pytest.raises(ValueError, match=r"ppo_lstm.*sb3-contrib.*vfl-env\[train\]"):
        main(tiny_args(tmp_path, algo="ppo_lstm", overrides=dict(TINY_LSTM)))


@pytest.mark.parametrize("kwargs, by", [({"shared_lstm": True, "enable_critic_lstm": False}, "files"),
                                        ({"enable_critic_lstm": False}, "files"),
                                        ({"n_lstm_layers": 2}, "sb3")])
def test_recurrent_ppo_from_elsewhere_acts_as_its_own_predict(tmp_path, kwargs, by):
    """A RecurrentPPO saved outside vfl train (no vfl_meta): the critic variants are read from the
    files, a two-layer LSTM runs through torch (with a warning); either way the actions are the
    model's own, and the model loads as RecurrentPPO (not as PPO, whose load would take it too)."""
    import warnings

    import gymnasium as gym
    from sb3_contrib import RecurrentPPO

    import vfl_env  # noqa: F401 - registers the env ids

    env = gym.make("vfl_env/FollowTheLeader-v1")
    RecurrentPPO("MlpLstmPolicy", env, seed=0, n_steps=16, batch_size=16, device="cpu",
                 policy_kwargs={"lstm_hidden_size": 8, **kwargs}).save(tmp_path / "m.zip")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        policy = SB3Policy.load(tmp_path / "m.zip")
    assert policy.loaded_by == by and type(policy.model).__name__ == "RecurrentPPO"
    assert (policy.actor is None) == (by == "sb3")
    rng = np.random.default_rng(2)
    state, lstm, start = None, None, np.ones(3, dtype=bool)
    for _ in range(12):
        obs = rng.normal(size=(3, 5)).astype(np.float32)
        action, state = policy.predict(obs, state, start)
        expected, lstm = policy.model.predict(obs, state=lstm, episode_start=start, deterministic=True)
        np.testing.assert_allclose(action, expected, rtol=0, atol=2e-6)
        start = rng.random(3) < 0.2
    sampled, _ = policy.predict(obs, state, start, deterministic=False)
    assert sampled.shape == (3, 2) and np.all(np.isfinite(sampled))


def test_a_state_without_episode_start_keeps_the_memory_and_a_wrong_state_is_refused(lstm_run):
    policy = SB3Policy.load(lstm_run[0])
    obs = np.random.default_rng(3).normal(size=(2, policy.obs_dim)).astype(np.float32)
    first, state = policy.predict(obs, None)
    kept, _ = policy.predict(obs, state)  # as sb3-contrib: no episode_start, no restart
    restarted, _ = policy.predict(obs, state, np.ones(2, dtype=bool))
    np.testing.assert_array_equal(restarted, first)
    assert not np.array_equal(kept, first)
    with pytest.raises(ValueError, match=r"state must have shape \(2, 141\).*got \(2, 12\)"):
        policy.predict(obs, state[:, :12])
