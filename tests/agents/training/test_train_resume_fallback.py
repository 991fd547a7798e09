"""--resume skips a damaged newest checkpoint (cut short after it was written: a copy, a full disk) for
the newest intact one and says so (agents/training/resume.py)."""

import pickle
import zipfile

import pytest

from agents.training.checkpoints import checkpoint_files
from agents.training.resume import checkpoint_damage
from agents.training.train import TrainArgs, main


def _checkpoint(folder, n, state=b"state"):
    files = checkpoint_files(folder, n)
    with zipfile.ZipFile(files["model"], "w") as zf:
        zf.writestr("data", "x" * 1000)
    files["state"].write_bytes(pickle.dumps(state))
    return files


def test_checkpoint_damage_finds_cut_files(tmp_path):
    files = _checkpoint(tmp_path, 128)
    assert checkpoint_damage(tmp_path, 128) is None
    files["state"].write_bytes(files["state"].read_bytes()[:-3])
    assert checkpoint_damage(tmp_path, 128).startswith("model_state_128_steps.pkl: cut short")
    files = _checkpoint(tmp_path, 256)
    files["model"].write_bytes(files["model"].read_bytes()[:40])
    assert checkpoint_damage(tmp_path, 256).startswith("model_256_steps.zip: not a complete zip")
    files = _checkpoint(tmp_path, 384)
    files["vecnormalize"].write_bytes(b"")
    assert checkpoint_damage(tmp_path, 384) == ("model_vecnormalize_384_steps.pkl: cut short (0 bytes, "
                                                "no pickle end)")


@pytest.mark.parametrize("cut", ["model", "state"])
def test_resume_falls_back_to_the_newest_intact_checkpoint(tmp_path, tiny_args, monkeypatch, capsys, cut,
                                                           interrupt_training):
    run = tmp_path / "run"
    interrupt_training(monkeypatch, 384, after_step=True)  # after the third checkpoint
    with pytest.raises(KeyboardInterrupt):
        main(tiny_args(run, total_timesteps=512, checkpoint_freq=128))
    monkeypatch.undo()
    newest = checkpoint_files(run / "checkpoints", 384)[cut]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    capsys.readouterr()
    summary = main(TrainArgs(resume=str(run), progress_bar=False))
    assert summary["resumed_from"].endswith("model_256_steps.zip") and summary["total_timesteps"] == 512
    err = capsys.readouterr().err
    assert f"skipped the damaged checkpoint at 384 steps ({newest.name}: " in err
    assert "resuming from the newest intact one, at 256 steps (model_256_steps.zip)" in err
    assert checkpoint_damage(run / "checkpoints", 384) is None  # written again on the way to 512


def test_resume_with_every_checkpoint_damaged_says_which(tmp_path):
    import json

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "train_args.json").write_text(json.dumps({"args": {"checkpoint_freq": 128}, "summary": None}))
    for n in (128, 256):
        files = _checkpoint(run / "checkpoints", n)
        files["model"].write_bytes(b"PK")
    with pytest.raises(ValueError, match=r"every checkpoint in .* is damaged: 256 steps "
                                         r"\(model_256_steps.zip: not a complete zip .*\); 128 steps"):
        main(TrainArgs(resume=str(run), progress_bar=False))
