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
