"""Tiny training runs: save, load, evaluate; seeding; hyperparameter files; SAC and TD3."""

import json

import numpy as np
import pytest
import torch

from agents.policies.sb3 import SB3Policy, read_meta
from agents.training.train import ALGOS, HELD_OUT, TrainArgs, load_hyperparams, main


def test_tiny_run_saves_loads_and_evaluates(tiny_run):
    save, summary = tiny_run
    assert summary["total_timesteps"] >= 256
    for name in ("model.zip", "vecnormalize.pkl", "train_args.json"):
        assert (save / name).is_file()
    assert json.loads((save / "train_args.json").read_text())["args"]["seed"] == 0
    meta = read_meta(save)
    assert meta["observation_names"] == ["p1", "p2", "phi", "p1_star", "p2_star"]
    assert meta["history"] == 4
    from agents.benchmark.harness import run

    bench = run([f"sb3:{save}", "fl-speed"], ["paper"], seeds=[0, 1], noise_levels=[0.0], max_steps=30,
                slots=[(1.0, -1.0)], progress=False)
    assert {r["policy"] for r in bench.records} == {f"sb3:{save}", "fl-speed"}
    assert all(np.isfinite(r["rms"]) for r in bench.records)


def test_same_seed_identical_parameters(tmp_path, tiny_args):
    a = main(tiny_args(tmp_path / "a", total_timesteps=128))
    b = main(tiny_args(tmp_path / "b", total_timesteps=128))
    pa = SB3Policy.load(a["model"]).model.policy.state_dict()
    pb = SB3Policy.load(b["model"]).model.policy.state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    c = main(tiny_args(tmp_path / "c", total_timesteps=128, seed=1))
    pc = SB3Policy.load(c["model"]).model.policy.state_dict()
    assert not all(torch.equal(pa[k], pc[k]) for k in pa)


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_run(tmp_path, algo, tiny_args):
    summary = main(tiny_args(tmp_path, algo=algo, total_timesteps=160,
                             overrides={"learning_starts": 64, "batch_size": 32, "buffer_size": 1000}))
    policy = SB3Policy.load(tmp_path)
    action, state = policy.predict(np.zeros(5, dtype=np.float32))
    assert action.shape == (2,) and summary["algo"] == algo


def test_formation_training_with_parameter_sharing(tmp_path, tiny_args):
    summary = main(tiny_args(tmp_path, env="formation", n_followers=2, total_timesteps=256))
    assert summary["env"] == "formation"
    from agents.benchmark.harness import run

    bench = run([f"sb3:{tmp_path}"], ["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)],
                n_followers=2, max_steps=20, progress=False)
    assert [r["follower"] for r in bench.records] == [0, 1]
    assert "amplification" in bench.summary()[0]


def test_hyperparameter_files_cover_every_algo_and_env():
    for algo in ALGOS:
        for env in ("single", "formation"):
            hp = load_hyperparams(algo, env)
            assert hp["n_envs"] >= 1 and float(hp["n_timesteps"]) > 0 and hp["history"] >= 1


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(ValueError, match="algo"):
        main(TrainArgs(algo="dqn", save_dir=str(tmp_path)))
    with pytest.raises(ValueError, match="no entry"):
        bad = tmp_path / "hp.yml"
        bad.write_text("other/Env-v0: {n_envs: 1}\n")
        main(TrainArgs(hyperparams=str(bad), save_dir=str(tmp_path / "run")))


def test_single_follower_trains_on_the_distribution_and_redraws_scenarios(tmp_path, tiny_args, monkeypatch):
    """Every training config passes the held-out guard, and the groups are re-drawn during training."""
    import agents.training.scenario_env as scenario_env
    from agents.benchmark.distribution import check_training

    checked = []

    def guard(config):
        check_training(config)
        checked.append(config["desired"])

    monkeypatch.setattr(scenario_env, "check_training", guard)
    assert set(HELD_OUT) == {"paper", "weave", "figure_eight", "stop_and_go"}
    main(tiny_args(tmp_path, n_envs=4, total_timesteps=4 * 64 * 4,
                   overrides={**TINY_OVERRIDES}, hyperparams=None))
    meta = read_meta(tmp_path)
    assert meta["features"] == "slot_error" and meta["action_rate_weight"] > 0
    redraw = meta["scenarios"]["redraw_every"]
    groups = 4 // min(4, meta["scenarios"]["envs_per_group"])
    assert len(checked) == groups * (1 + 4 // redraw)  # 4 rollouts: the first draw and the re-draws
    assert len(set(checked)) == len(checked)


TINY_OVERRIDES = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}


def test_checkpoints_eval_callback_and_tensorboard(tmp_path, tiny_args):
    main(tiny_args(tmp_path, total_timesteps=256, checkpoint_freq=128, eval_freq=128, eval_episodes=4,
                   tensorboard=True))
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "model_128_steps.zip", "model_256_steps.zip",
        "model_state_128_steps.pkl", "model_state_256_steps.pkl",
        "model_vecnormalize_128_steps.pkl", "model_vecnormalize_256_steps.pkl"]
    evals = np.load(tmp_path / "eval" / "evaluations.npz")
    assert list(evals["timesteps"]) == [128, 256] and evals["results"].shape == (2, 4)
    assert any((tmp_path / "tb").rglob("events.out.tfevents.*"))


def test_cli_refuses_a_setting_sb3_rejects_and_leaves_the_run_folder_reusable(tmp_path):
    from agents.cli import main as cli

    run = tmp_path / "run"
    argv = ["train", "--set", '{"learning_rate": "abc"}', "--total-timesteps", "64", "--n-envs", "1",
            "--save-dir", str(run), "--no-progress"]
    with pytest.raises(SystemExit, match="vfl train: PPO refused its settings .*learning_rate.*abc"):
        cli(argv)
    assert not run.exists()  # nothing written: the same command may run again
    with pytest.raises(SystemExit, match="refused its settings"):
        cli(argv)


def test_cli_refuses_an_unknown_algorithm_keyword_without_a_traceback(tmp_path):
    from agents.cli import main as cli

    with pytest.raises(SystemExit, match="vfl train: .*bogus_kw"):
        cli(["train", "--set", '{"bogus_kw": 1}', "--total-timesteps", "64", "--n-envs", "1",
             "--save-dir", str(tmp_path / "run"), "--no-progress"])


def test_run_folder_holds_the_logger_and_no_temp_files(tmp_path, tiny_args, monkeypatch):
    import tempfile

    systmp = tmp_path / "systmp"
    systmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(systmp))  # SB3's default logger folder goes here
    save = tmp_path / "run"
    main(tiny_args(save, total_timesteps=128))
    assert not list(systmp.glob("SB3-*"))  # no empty SB3-<timestamp> folder (torch may cache here)
    assert (save / "logs" / "progress.csv").stat().st_size > 0
    assert sorted(p.name for p in save.iterdir()) == [
        "logs", "model.zip", "train_args.json", "vecnormalize.pkl"]  # no leftover .tmp files
    with pytest.raises(ValueError, match=r"--save-dir .*run.* exists and is not empty; pass --overwrite"):
        main(tiny_args(save, total_timesteps=128))
    before = (save / "model.zip").stat().st_mtime_ns
    main(tiny_args(save, total_timesteps=128, overwrite=True))
    assert (save / "model.zip").stat().st_mtime_ns != before


def test_cli_refuses_bad_output_paths_before_training(tmp_path):
    from agents.cli import main as cli

    full = tmp_path / "full"
    full.mkdir()
    (full / "model.zip").write_text("keep")
    base = ["train", "--total-timesteps", "64", "--n-envs", "1", "--no-progress"]
    with pytest.raises(SystemExit, match=r"vfl train: --save-dir .*full.*--overwrite"):
        cli(base + ["--save-dir", str(full)])
    assert (full / "model.zip").read_text() == "keep"
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(SystemExit, match=r"--save-dir .*a_file.* is a file"):
        cli(base + ["--save-dir", str(tmp_path / "a_file")])
    with pytest.raises(SystemExit, match=r"--save-dir .*a_file/run.*is a file, not a folder"):
        cli(base + ["--save-dir", str(tmp_path / "a_file" / "run")])
    with pytest.raises(SystemExit, match=r"--json .* is a folder"):
        cli(base + ["--save-dir", str(tmp_path / "new"), "--json", str(full)])
    assert not (tmp_path / "new").exists()  # refused before any work


def test_an_interrupted_run_resumes_to_its_total(tmp_path, tiny_args, monkeypatch, interrupt_training):
    """Ctrl-C after the 256-step checkpoint; --resume continues from it to the run's 512 steps."""
    run = tmp_path / "run"
    interrupt_training(monkeypatch, 256, after_step=True)  # the first step after the checkpoint
    with pytest.raises(KeyboardInterrupt):
        main(tiny_args(run, total_timesteps=512, checkpoint_freq=128))
    monkeypatch.undo()
    assert not (run / "model.zip").exists()
    assert json.loads((run / "train_args.json").read_text())["summary"] is None
    summary = main(TrainArgs(resume=str(run), progress_bar=False))
    assert summary["total_timesteps"] == 512
    assert summary["resumed_from"].endswith("model_256_steps.zip")
    assert (run / "checkpoints" / "model_512_steps.zip").is_file()
    policy = SB3Policy.load(run)
    action, _ = policy.predict(np.zeros(5, dtype=np.float32))
    assert action.shape == (2,) and np.all(np.isfinite(action))
    assert policy.normalizer.obs_rms.count > 500  # the statistics went on from the checkpoint's ~256
    assert (run / "logs" / "progress.csv").stat().st_size > 0  # the first part's log is kept
    assert (run / "logs" / "progress_from_256.csv").stat().st_size > 0
    stored = json.loads((run / "train_args.json").read_text())
    assert stored["summary"]["total_timesteps"] == 512 and stored["args"]["total_timesteps"] == 512


def test_resume_needs_a_run_folder_with_checkpoints(tmp_path, tiny_args):
    with pytest.raises(ValueError, match=r"--resume '.*nothing': no train_args.json"):
        main(TrainArgs(resume=str(tmp_path / "nothing")))
    from agents.cli import main as cli

    with pytest.raises(SystemExit, match=r"vfl train: --resume '.*nothing': no train_args.json"):
        cli(["train", "--resume", str(tmp_path / "nothing")])
    run = tmp_path / "run"
    main(tiny_args(run, total_timesteps=128))  # no --checkpoint-freq
    with pytest.raises(ValueError, match=r"no checkpoint in .*--checkpoint-freq"):
        main(TrainArgs(resume=str(run)))
