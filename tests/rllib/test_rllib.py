"""The Ray RLlib backend: train a few PPO iterations, checkpoint, resume, evaluate with rllib:PATH.

Runs only where ``ray[rllib]`` is installed (its own venv with gymnasium 1.2.2: ``make test-rllib``).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="Ray RLlib is not installed (the rllib extra: make test-rllib)")
pytest.importorskip("ray.rllib", reason="Ray RLlib is not installed (the rllib extra: make test-rllib)")

from agents.benchmark.distribution import HELD_OUT_MANEUVERS, HELD_OUT_SLOTS  # noqa: E402
from agents.policies.rllib import RLlibPolicy, find_checkpoint  # noqa: E402
from agents.training.rllib.train import RLlibTrainArgs, build_config, main  # noqa: E402

TINY = {"train_batch_size_per_learner": 300, "minibatch_size": 150, "num_epochs": 1}


@pytest.fixture(scope="module")
def ray_two_cpus():
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING", log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, ray_two_cpus):
    """Two PPO iterations with one remote env runner (it must find the registered env by name)."""
    save = tmp_path_factory.mktemp("rllib") / "run"
    args = RLlibTrainArgs(rllib_env="pettingzoo", env_runners=1, iterations=2, train_batch=300,
                          save_dir=str(save), eval_seeds=1, eval_noise=(0.0,), eval_max_steps=40,
                          progress_bar=False, overrides=TINY)
    summary = main(args)
    return save, summary


def test_training_writes_a_checkpoint_progress_and_evaluation(run_dir):
    save, summary = run_dir
    assert summary["iterations"] == 2
    assert summary["env_steps"] >= 600
    assert summary["follower_steps"] >= summary["env_steps"]  # 3 followers per env step while live
    assert find_checkpoint(save) == save / "checkpoint"
    meta = json.loads((save / "checkpoint" / "vfl_meta.json").read_text())
    assert meta["module_id"] == "shared" and meta["observation_names"][:2] == ["p1", "p2"]
    rows = [json.loads(line) for line in (save / "progress.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]
    evaluation = json.loads((save / "evaluation.json").read_text())
    policies = {r["policy"] for r in evaluation["records"]}
    assert policies == {f"rllib:{save / 'checkpoint'}"}
    assert {r["maneuver"] for r in evaluation["records"]} == {"paper", "weave", "figure_eight", "stop_and_go"}
    assert {r["follower"] for r in evaluation["records"]} == {0, 1, 2}


def _module_state(module) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in module.get_state().items()}


def test_resume_restores_the_saved_weights(run_dir):
    save, _ = run_dir
    saved = RLlibPolicy.load(save)
    args = RLlibTrainArgs(rllib_env="pettingzoo", env_runners=0, train_batch=300, overrides=TINY,
                          save_dir=str(save))
    algo = build_config(args).build_algo()
    try:
        fresh = _module_state(algo.get_module("shared"))
        algo.restore_from_path(str(find_checkpoint(save).resolve()))
        restored = _module_state(algo.get_module("shared"))
    finally:
        algo.stop()
    want = _module_state(saved.module)  # the learner's module: the env runner's has no value head
    want = {k: v for k, v in want.items() if k in restored}
    assert any(k.startswith("pi.") for k in want) and restored.keys() == want.keys()
    for key in want:
        np.testing.assert_allclose(restored[key], want[key], err_msg=key)
    assert any(not np.allclose(fresh[k], want[k]) for k in want)  # the restore changed something


def test_resume_continues_training(run_dir, tmp_path):
    save, _ = run_dir
    out = tmp_path / "resumed"
    summary = main(RLlibTrainArgs(env_runners=0, iterations=1, train_batch=300, save_dir=str(out),
                                  resume=str(save), eval_seeds=0, progress_bar=False, overrides=TINY))
    assert summary["iterations"] == 1
    assert (out / "checkpoint" / "rllib_checkpoint.json").is_file()
    assert "evaluation" not in summary


def test_vfl_evaluate_scores_the_checkpoint(run_dir, capsys):
    from agents.cli import main as vfl

    save, _ = run_dir
    spec = f"rllib:{save}"
    code = vfl(["evaluate", "--policies", spec, "observer", "--maneuvers", "paper", "--seeds", "1",
                "--noise", "0", "--max-steps", "30", "--n-followers", "3", "--no-progress-bar"])
    assert code == 0
    text = capsys.readouterr().out
    assert spec in text and "observer" in text


def test_predict_is_the_clipped_mean_on_a_batch(run_dir):
    import torch

    from vfl_env import formation_v1

    save, _ = run_dir
    env = formation_v1.parallel_env(n_followers=3)
    policy = RLlibPolicy.load(save, env)
    obs = np.stack(list(env.reset(seed=3)[0].values()))
    obs = np.concatenate([obs, 50.0 * obs])  # far outside the training data: actions saturate
    action, state = policy.predict(obs, state="kept", deterministic=True)
    assert action.shape == (6, 2) and action.dtype == np.float32 and state == "kept"
    with torch.no_grad():
        mean = policy.module.forward_inference({"obs": torch.from_numpy(obs)})["action_dist_inputs"][:, :2]
    # float32 matmuls of different batch shapes may differ in the last bit (BLAS blocking)
    np.testing.assert_allclose(action, np.clip(mean.numpy(), -1, 1), rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(action) <= 1.0)
    one, _ = policy.predict(obs[0])
    np.testing.assert_allclose(one, action[0], rtol=1e-5, atol=1e-6)
    sampled, _ = policy.predict(obs, deterministic=False)
    assert sampled.shape == (6, 2) and not np.allclose(sampled, action)


def test_loader_refuses_a_mismatched_env_and_bad_paths(run_dir, tmp_path):
    from agents.policies import make_policy
    from vfl_env import formation_v1

    save, _ = run_dir
    known = formation_v1.parallel_env(n_followers=2, leader_velocity="known")
    with pytest.raises(ValueError, match="leader_velocity='hidden'"):
        make_policy(f"rllib:{save}", known)
    env = formation_v1.parallel_env(n_followers=2)
    with pytest.raises(ValueError, match="does not exist"):
        make_policy(f"rllib:{tmp_path / 'nowhere'}", env)
    with pytest.raises(ValueError, match="not an RLlib checkpoint"):
        make_policy(f"rllib:{tmp_path}", env)
    with pytest.raises(ValueError, match="needs a PATH"):
        make_policy("rllib:", env)
    policy = make_policy(f"rllib:{save}", env)
    with pytest.raises(ValueError,
                       match=r"expects observations of shape \(5,\).*got an observation of shape \(1, 4\)"):
        policy.predict(np.zeros(4, dtype=np.float32))


def test_single_env_by_id_on_a_remote_runner(ray_two_cpus, tmp_path):
    """The "vfl_env:vfl_env/FollowTheLeader-v1" form: the runner imports vfl_env itself."""
    summary = main(RLlibTrainArgs(env="single", env_runners=1, iterations=1, train_batch=200,
                                  save_dir=str(tmp_path), eval_seeds=1, eval_noise=(0.0,), eval_max_steps=20,
                                  progress_bar=False, overrides={"minibatch_size": 100, "num_epochs": 1}))
    assert summary["env_runner_nodes"] == 1 and summary["env_steps"] == summary["follower_steps"] >= 200
    assert RLlibPolicy.load(tmp_path).meta["module_id"] == "default_policy"
    records = json.loads((tmp_path / "evaluation.json").read_text())["records"]
    # the held-out evaluation of vfl evaluate: every held-out maneuver at every held-out slot, one seed
    assert {r["follower"] for r in records} == {0}
    assert len(records) == len(HELD_OUT_MANEUVERS) * len(HELD_OUT_SLOTS)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="env_runners must be an integer >= 0, got -1"):
        main(RLlibTrainArgs(env_runners=-1))
    with pytest.raises(ValueError, match="rllib_env must be one of"):
        main(RLlibTrainArgs(rllib_env="gpu"))
