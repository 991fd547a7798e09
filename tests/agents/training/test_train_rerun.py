"""vfl train over an earlier run: --overwrite removes that run's files (and only those), --resume takes
every setting from the run's train_args.json and refuses others, a refused run leaves no folder."""

import json
import warnings

import pytest

from agents.training.train import TrainArgs, main


def _cli(argv):
    from agents.cli import main as cli

    return cli(["train", *argv])


def test_overwrite_removes_the_earlier_runs_files_so_resume_cannot_pick_them_up(tmp_path, tiny_args):
    run = tmp_path / "run"
    main(tiny_args(run, seed=3, total_timesteps=256, checkpoint_freq=128, eval_freq=128, tensorboard=True))
    assert (run / "checkpoints" / "model_256_steps.zip").is_file() and (run / "eval").is_dir()
    (run / "notes.txt").write_text("mine")
    (run / "logs" / "mine.txt").write_text("mine too")
    (run / "checkpoints" / ".model_128_steps.zip.abcd1234.zip").write_text("a temp file of a killed run")
    main(tiny_args(run, seed=1, total_timesteps=128, overwrite=True))
    assert sorted(p.name for p in run.iterdir()) == [
        "logs", "model.zip", "notes.txt", "train_args.json", "vecnormalize.pkl"]
    assert sorted(p.name for p in (run / "logs").iterdir()) == ["mine.txt", "progress.csv"]
    assert (run / "notes.txt").read_text() == "mine"
    assert json.loads((run / "train_args.json").read_text())["args"]["seed"] == 1
    with pytest.raises(ValueError, match=r"no checkpoint in .*--checkpoint-freq"):
        main(TrainArgs(resume=str(run), progress_bar=False))
    with pytest.raises(SystemExit, match=r"^vfl train: --resume .*: no checkpoint in "):
        _cli(["--resume", str(run), "--no-progress"])


def test_overwrite_keeps_the_earlier_run_when_the_new_settings_are_refused(tmp_path, tiny_args):
    run = tmp_path / "run"
    main(tiny_args(run, total_timesteps=128, checkpoint_freq=128))
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    with pytest.raises(SystemExit, match="refused its settings"):
        _cli(["--set", "learnin_rate=0.001", "--total-timesteps", "64", "--n-envs", "1", "--no-progress",
              "--save-dir", str(run), "--overwrite"])
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before


@pytest.fixture(scope="module", name="stored_run")
def stored_run_fixture(tmp_path_factory):
    """A finished run with seed 3, 128 steps and no checkpoints."""
    run = tmp_path_factory.mktemp("stored") / "run"
    main(TrainArgs(seed=3, total_timesteps=128, n_envs=2, save_dir=str(run), progress_bar=False,
                   overrides={"n_steps": 64, "batch_size": 64}, eval_seeds=0))
    return run


@pytest.mark.parametrize("flags, refused", [
    (["--total-timesteps", "8192"], "--total-timesteps 8192 differs from its 128 (drop the flag)"),
    (["--seed", "0"], "--seed 0 differs from its 3 (drop the flag)"),  # given, though 0 is the default
    (["--seed", "1", "--set", "gamma=0.5"],
     '--seed 1 differs from its 3; --set {"gamma": 0.5} differs from its {"n_steps": 64, "batch_size": 64} '
     '(drop the flags)'),
    (["--eval-freq", "1000"], "--eval-freq 1000 differs from its 0 (drop the flag)"),
    (["--tensorboard"], "--tensorboard differs from its off (drop the flag)"),
    (["--overwrite"], "--overwrite would remove the run being resumed (drop the flag)"),
])
def test_resume_refuses_a_flag_that_differs_from_train_args_json(stored_run, flags, refused):
    with pytest.raises(SystemExit) as info:
        _cli(["--resume", str(stored_run), "--no-progress", *flags])
    message = str(info.value)
    assert message == (f"vfl train: --resume takes every setting from "
                       f"{str(stored_run / 'train_args.json')!r}; {refused}")


def test_resume_takes_the_same_values_and_the_flags_that_do_not_change_the_run(stored_run, tmp_path):
    """Those pass the check (and reach the next error: this run has no checkpoint to resume from)."""
    for flags in (["--seed", "3", "--total-timesteps", "128", "--save-dir", str(stored_run)],
                  ["--verbose", "1", "--json", str(tmp_path / "summary.json")]):
        with pytest.raises(SystemExit, match=r"^vfl train: --resume .*: no checkpoint in "):
            _cli(["--resume", str(stored_run), "--no-progress", *flags])


def test_resume_in_code_refuses_a_setting_other_than_its_default_that_differs(stored_run):
    with pytest.raises(ValueError, match=r"--total-timesteps 8192 differs from its 128 \(drop the flag\)$"):
        main(TrainArgs(resume=str(stored_run), total_timesteps=8192, progress_bar=False))
    with pytest.raises(ValueError, match=r"--save-dir elsewhere differs from --resume"):
        main(TrainArgs(resume=str(stored_run), save_dir="elsewhere"))


def test_a_refused_setting_leaves_no_folder_and_no_warnings(tmp_path, capsys):
    base = ["--total-timesteps", "64", "--n-envs", "1", "--no-progress", "--eval-seeds", "0"]
    for setting in ("learnin_rate=0.001", "learning_rate=abc"):
        run = tmp_path / "runs" / "x"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with pytest.raises(SystemExit, match=r"^vfl train: PPO refused its settings"):
                _cli([*base, "--set", setting, "--save-dir", str(run)])
        assert not (tmp_path / "runs").exists()
        assert [str(w.message) for w in caught] == [] and capsys.readouterr().err == ""
    with pytest.warns(UserWarning, match="mini-batch size"):  # an accepted run still shows SB3's warnings
        _cli([*base, "--set", "n_epochs=1", "--save-dir", str(run)])
    assert (run / "model.zip").is_file()


def test_lost_episodes_of_a_formation_are_counted_per_follower():
    from agents.training.score import score_lines

    result = {"maneuvers": ["a", "b", "c", "d"], "slots": [[1, 0]] * 4, "seeds": 1, "wall_time_s": 2.0,
              "noise_levels": [0.0], "n_followers": 3,
              "scores": [{"policy": "model", "noise_std": 0.0, "rms": 0.1, "rms_lo": 0.1, "rms_hi": 0.1,
                          "lost": 30, "episodes": 48}]}
    assert score_lines(result)[1] == ("  at 0 px: model 0.1000 (30 of 48 follower-episodes lost: "
                                      "16 episodes x 3 followers)")
    single = {**result, "n_followers": 1,
              "scores": [{**result["scores"][0], "lost": 3, "episodes": 16}]}
    assert score_lines(single)[1] == "  at 0 px: model 0.1000 (3 of 16 episodes lost)"
