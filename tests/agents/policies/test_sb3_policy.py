"""Loading a saved follower: history semantics, refusing mismatched observation spaces."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

import vfl_env  # noqa: F401
from agents.policies import make_policy
from agents.policies.features import VecFeatures
from agents.policies.history import History, VecHistory
from agents.policies.sb3 import SB3Policy
from agents.training.vec import VectorEnvAdapter
from vfl_env import FollowTheLeaderVectorEnv

ENV_ID = "vfl_env/FollowTheLeader-v1"


def test_mismatched_observation_space_is_refused_with_both_shapes(tiny_run):
    save, _ = tiny_run
    env = gym.make(ENV_ID, leader_velocity="known")
    with pytest.raises(ValueError) as err:
        make_policy(f"sb3:{save}", env)
    msg = str(err.value)
    assert "(5,)" in msg and "(7,)" in msg and "v_leader" in msg and "phi" in msg
    with pytest.raises(ValueError, match=r"\(4,\)"):
        SB3Policy.load(save, gym.make(ENV_ID, sensing="position"))


def test_model_without_metadata_must_match_the_env_shape(tmp_path):
    env = gym.make(ENV_ID, sensing="position")
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu")
    model.save(tmp_path / "plain.zip")
    policy = make_policy(f"sb3:{tmp_path / 'plain.zip'}", env)  # fits: (4,) == (4,)
    action, _ = policy.predict(env.reset(seed=0)[0])
    assert action.shape == (2,)
    with pytest.raises(ValueError, match=r"shape \(4,\).*shape \(5,\)"):
        make_policy(f"sb3:{tmp_path / 'plain.zip'}", gym.make(ENV_ID))


def test_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no SB3 model"):
        make_policy(f"sb3:{tmp_path / 'nothing.zip'}", gym.make(ENV_ID))
    with pytest.raises(ValueError, match="PATH"):
        make_policy("sb3:", gym.make(ENV_ID))


def test_policy_sees_what_the_training_wrappers_built(tiny_run):
    """SB3Policy.predict == model.predict on the VecFeatures + VecHistory + VecNormalize(training=False)
    obs."""
    save, _ = tiny_run
    policy = SB3Policy.load(save)
    assert policy.features == "slot_error"
    raw = FollowTheLeaderVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, max_steps=12,
                                   noise_std=1.0)
    names = ("p1", "p2", "phi", "p1_star", "p2_star")
    venv = VecNormalize.load(str(save / "vecnormalize.pkl"),
                             VecHistory(VecFeatures(VectorEnvAdapter(raw), names), 4))
    venv.training = False
    venv.seed(7)
    wrapped = venv.reset()
    ref = FollowTheLeaderVectorEnv(num_envs=2, max_steps=12, noise_std=1.0)
    obs, _ = ref.reset(seed=[7, 8])
    state, start = None, np.ones(2, dtype=bool)
    for _ in range(12):  # one whole episode
        expected, _ = policy.model.predict(wrapped, deterministic=True)
        action, state = policy.predict(obs, state, start, deterministic=True)
        np.testing.assert_allclose(action, np.clip(expected, -1, 1), atol=1e-6)
        start[:] = False
        wrapped, _, _, _ = venv.step(action)
        obs, _, _, _, _ = ref.step(action)


def test_history_layout():
    h = History(length=3, obs_dim=2, act_dim=2)
    v = h.reset(np.array([[1.0, 2.0]]))
    np.testing.assert_array_equal(v[0], [1, 2, 1, 2, 1, 2, 0, 0, 0, 0, 0, 0])
    v = h.push(np.array([[3.0, 4.0]]), np.array([[0.5, -0.5]]))
    np.testing.assert_array_equal(v[0], [3, 4, 1, 2, 1, 2, 0.5, -0.5, 0, 0, 0, 0])
    v = h.push(np.array([[5.0, 6.0]]), np.array([[0.1, 0.2]]))
    np.testing.assert_allclose(v[0], [5, 6, 3, 4, 1, 2, 0.1, 0.2, 0.5, -0.5, 0, 0])
    with pytest.raises(ValueError, match="history length"):
        History(length=0, obs_dim=2)


def test_the_shipped_follower_loads_and_holds_a_held_out_slot():
    """agents/pretrained: its metadata matches the training recipe, and it keeps a held-out slot."""
    from agents.benchmark.harness import run
    from agents.policies.sb3 import PRETRAINED_DIR, read_meta

    meta = read_meta(PRETRAINED_DIR)
    assert meta["features"] == "slot_error" and meta["history"] >= 1 and meta["failure_penalty"] > 0
    bench = run(["pretrained"], ["weave"], seeds=[0], noise_levels=[1.0], slots=[(1.0, -1.0)],
                max_steps=300, progress=False)
    rec = bench.records[0]
    assert rec["success"] and rec["peak_late"] < 0.15


def test_normaliser_the_metadata_names_must_be_there_and_readable(tiny_run, tmp_path):
    import pickle
    import shutil

    save, _ = tiny_run
    run = tmp_path / "run"
    shutil.copytree(save, run)
    SB3Policy.load(run)  # complete: loads
    norm = run / "vecnormalize.pkl"
    data = norm.read_bytes()
    norm.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"normalisation statistics '.*run/vecnormalize.pkl' cannot be read"):
        make_policy(f"sb3:{run}", gym.make(ENV_ID))
    norm.write_bytes(pickle.dumps({"not": "a VecNormalize"}))
    with pytest.raises(ValueError, match=r"vecnormalize.pkl' hold a dict, not a VecNormalize"):
        SB3Policy.load(run)
    norm.unlink()
    with pytest.raises(ValueError, match=r"needs 'vecnormalize.pkl' .*run/vecnormalize.pkl.*is missing"):
        make_policy(f"sb3:{run}", gym.make(ENV_ID))
    with pytest.raises(ValueError, match="is missing"):  # the zip on its own, too
        SB3Policy.load(run / "model.zip")


def test_numpy_pass_matches_torch_and_gives_a_row_the_same_action_in_any_batch():
    """The shipped follower's deterministic actions: numpy against torch (~1e-6), and bit for bit the
    same for a row whether it comes alone or among others, at any offset."""
    import torch

    from agents.policies.sb3 import PRETRAINED_DIR

    policy = SB3Policy.load(PRETRAINED_DIR)
    assert policy.actor is not None and policy.numpy_note == ""
    rng = np.random.default_rng(0)
    x = (2 * rng.standard_normal((200, policy.model_shape[0]))).astype(np.float32)
    full = policy.actor(x)
    with torch.no_grad():
        expected, _ = policy.model.predict(x, deterministic=True)
    assert full.dtype == np.float32 and full.shape == (200, 2)
    np.testing.assert_allclose(full, expected, atol=1e-6)
    for n in (1, 2, 3, 5, 17, 64, 160):
        for start in (0, 7):
            assert np.array_equal(policy.actor(x[start:start + n]), full[start:start + n]), (n, start)
    # through predict, with the history: a batch of 12 rows equals 12 batches of one
    obs = rng.uniform(-1, 1, (12, 5)).astype(np.float32)
    together, state = policy.predict(obs, None, np.ones(12, dtype=bool))
    alone = [policy.predict(obs[i:i + 1], None, np.ones(1, dtype=bool))[0] for i in range(12)]
    assert np.array_equal(together, np.concatenate(alone))
    again, _ = policy.predict(obs[::-1], state[::-1], np.zeros(12, dtype=bool))
    one, _ = policy.predict(obs[-1:], state[-1:], np.zeros(1, dtype=bool))
    assert np.array_equal(again[:1], one)


@pytest.mark.parametrize("algo", ["sac", "td3", "a2c"])
def test_numpy_pass_covers_sac_td3_and_a2c_actors(algo):
    import torch
    from stable_baselines3 import A2C, SAC, TD3

    from agents.policies.sb3 import NumpyActor

    env = gym.make(ENV_ID)
    cls = {"sac": SAC, "td3": TD3, "a2c": A2C}[algo]
    extra = {"policy_kwargs": {"activation_fn": torch.nn.ReLU}} if algo == "a2c" else {}
    model = cls("MlpPolicy", env, device="cpu", seed=0, **extra)
    x = np.random.default_rng(1).standard_normal((32, 5)).astype(np.float32)
    expected, _ = model.predict(x, deterministic=True)
    actor = NumpyActor.of(model)
    np.testing.assert_allclose(actor(x), expected, atol=1e-6)
    assert np.array_equal(actor(x[3:4]), actor(x)[3:4])


def test_an_actor_the_numpy_pass_does_not_cover_runs_through_torch_with_a_warning(tmp_path):
    env = gym.make(ENV_ID)
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, device="cpu", use_sde=True)
    model.save(tmp_path / "sde.zip")
    with pytest.warns(UserWarning, match="StateDependentNoiseDistribution.*come from torch"):
        policy = SB3Policy.load(tmp_path / "sde.zip")
    assert policy.actor is None and "gSDE" in policy.numpy_note
    obs = env.reset(seed=0)[0]
    action, _ = policy.predict(obs)
    np.testing.assert_allclose(action, model.predict(obs, deterministic=True)[0], atol=0)
