"""An interrupted run resumed from a checkpoint ends with exactly the parameters of an uninterrupted one."""

import numpy as np
import pytest
import torch

from agents.policies.sb3 import SB3Policy
from agents.training.train import TrainArgs, main

OFF_POLICY = {"learning_starts": 100, "batch_size": 32, "buffer_size": 2000, "gradient_steps": 1}




@pytest.mark.parametrize("env, algo, eval_freq", [("single", "ppo", 256), ("formation", "ppo", 0),
                                                  ("single", "sac", 0), ("single", "ppo_lstm", 0)])
def test_a_resumed_run_is_bit_identical_to_an_uninterrupted_one(tmp_path, tiny_args, monkeypatch,
                                                                 interrupt_training, env, algo, eval_freq):
    """1024 steps, checkpoints every 256; Ctrl-C at step ~600 (mid-episode, after the scenario re-draw
    at 384), resume from the 512 checkpoint, finish: every tensor equals the uninterrupted run's."""
    changes = dict(total_timesteps=1024, checkpoint_freq=256, eval_freq=eval_freq, env=env, algo=algo,
                   hyperparams=None, n_followers=2)
    if algo in ("sac", "td3"):
        changes["overrides"] = OFF_POLICY
    whole = main(tiny_args(tmp_path / "whole", **changes))
    with monkeypatch.context() as patch:
        interrupt_training(patch, 600)
        with pytest.raises(KeyboardInterrupt):
            main(tiny_args(tmp_path / "cut", **changes))
    assert not (tmp_path / "cut" / "checkpoints" / "model_768_steps.zip").exists()
    resumed = main(TrainArgs(resume=str(tmp_path / "cut"), progress_bar=False))
    assert resumed["resumed_from"].endswith("model_512_steps.zip")
    assert resumed["total_timesteps"] == whole["total_timesteps"] == 1024
    a = SB3Policy.load(whole["model"]).model
    b = SB3Policy.load(resumed["model"]).model
    params_a, params_b = a.get_parameters(), b.get_parameters()  # policy and optimiser states
    assert params_a.keys() == params_b.keys()
    for name in params_a:
        sa, sb = params_a[name], params_b[name]
        flat_a = [t for t in torch.utils._pytree.tree_leaves(sa) if isinstance(t, torch.Tensor)]
        flat_b = [t for t in torch.utils._pytree.tree_leaves(sb) if isinstance(t, torch.Tensor)]
        assert len(flat_a) == len(flat_b) > 0
        assert all(torch.equal(x, y) for x, y in zip(flat_a, flat_b)), name
    ra = SB3Policy.load(whole["model"]).normalizer.obs_rms
    rb = SB3Policy.load(resumed["model"]).normalizer.obs_rms
    assert np.array_equal(ra.mean, rb.mean) and ra.count == rb.count
    if eval_freq:  # the eval log goes on from the checkpoint, with the same scores
        ea = np.load(tmp_path / "whole" / "eval" / "evaluations.npz")
        eb = np.load(tmp_path / "cut" / "eval" / "evaluations.npz")
        assert list(ea["timesteps"]) == list(eb["timesteps"]) == [256, 512, 768, 1024]
        assert np.array_equal(ea["results"], eb["results"])


def test_a_checkpoint_holds_the_state_the_model_zip_does_not(tmp_path, tiny_args):
    import pickle

    main(tiny_args(tmp_path, algo="td3", total_timesteps=256, checkpoint_freq=128, overrides=OFF_POLICY))
    folder = tmp_path / "checkpoints"
    assert {p.name for p in folder.iterdir()} == {
        f"model_{kind}{n}_steps.{ext}" for n in (128, 256)
        for kind, ext in (("", "zip"), ("state_", "pkl"), ("vecnormalize_", "pkl"),
                          ("replay_buffer_", "pkl"))}
    with open(folder / "model_state_128_steps.pkl", "rb") as fh:
        state = pickle.load(fh)
    assert state["num_timesteps"] == 128 and set(state["rng"]) == {"python", "numpy", "torch", "action_space"}
    assert [name for name, _ in state["env"]][-1] == "ScenarioVecEnv" and state["env"][-1][1]["draw"] == 0
    with open(folder / "model_replay_buffer_128_steps.pkl", "rb") as fh:
        assert pickle.load(fh).size() == 128 // 2  # 2 envs: one transition per env step


def test_a_checkpoint_without_its_state_file_still_resumes(tmp_path, tiny_args, monkeypatch,
                                                          interrupt_training):
    """A checkpoint folder of the older format (model and normaliser only): the envs restart their
    episodes, the run goes on from the checkpoint's statistics to its total."""
    with monkeypatch.context() as patch:
        interrupt_training(patch, 256)
        with pytest.raises(KeyboardInterrupt):
            main(tiny_args(tmp_path, total_timesteps=512, checkpoint_freq=256))
    (tmp_path / "checkpoints" / "model_state_256_steps.pkl").unlink()
    summary = main(TrainArgs(resume=str(tmp_path), progress_bar=False))
    assert summary["total_timesteps"] == 512 and summary["resumed_from"].endswith("model_256_steps.zip")
    policy = SB3Policy.load(tmp_path)
    assert policy.normalizer.obs_rms.count > 500
    action, _ = policy.predict(np.zeros(5, dtype=np.float32))
    assert np.all(np.isfinite(action))
