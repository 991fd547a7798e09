"""vfl example copies the shipped example follower into the user's folder."""

import os

import pytest

from agents.cli import main
from agents.cli.example import EXAMPLES_DIR


def test_example_writes_the_shipped_follower_and_keeps_a_file_there(tmp_path, capsys):
    assert main(["example", "--out", str(tmp_path / "mine")]) == 0
    written = tmp_path / "mine" / "my_follower.py"
    assert written.read_text() == (EXAMPLES_DIR / "my_follower.py").read_text()
    assert "def make(env)" in written.read_text() and str(written) in capsys.readouterr().err
    written.write_text("mine")
    with pytest.raises(SystemExit, match="exists; give --overwrite"):
        main(["example", "--out", str(tmp_path / "mine")])
    assert written.read_text() == "mine"
    assert main(["example", "my_follower", "--out", str(tmp_path / "mine"), "--overwrite"]) == 0
    assert "def make(env)" in written.read_text()


def test_example_leaves_a_symlink_alone(tmp_path):
    target = tmp_path / "elsewhere.py"
    target.write_text("keep")
    os.symlink(target, tmp_path / "my_follower.py")
    with pytest.raises(SystemExit, match="not a regular file"):
        main(["example", "--out", str(tmp_path), "--overwrite"])
    assert target.read_text() == "keep"


def test_the_clone_examples_folder_is_the_shipped_one():
    from pathlib import Path

    clone = Path(__file__).resolve().parents[3] / "examples" / "my_follower.py"
    assert clone.read_text() == (EXAMPLES_DIR / "my_follower.py").read_text()
