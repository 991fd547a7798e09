"""Progress bars only on a terminal, unless --progress; --progress with --no-progress is refused."""

import io

import pytest

import agents.benchmark.harness as harness
from agents.cli import main


class _Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


def _progress_of(monkeypatch, argv, tty):
    seen = {}

    def fake_run(*args, progress=True, **kwargs):
        seen["progress"] = progress
        raise SystemExit(0)  # no need to run the benchmark itself

    monkeypatch.setattr(harness, "run", fake_run)
    monkeypatch.setattr("sys.stderr", _Stream(tty))
    with pytest.raises(SystemExit):
        main(["evaluate", "--policies", "observer", "--seeds", "1", *argv])
    return seen["progress"]


@pytest.mark.parametrize("argv, tty, progress", [
    ([], True, True),                   # a terminal: bars
    ([], False, False),                 # a log file or a pipe: none
    (["--progress"], False, True),      # forced
    (["--no-progress"], True, False),   # off by its flag
])
def test_progress_follows_the_terminal(monkeypatch, argv, tty, progress):
    assert _progress_of(monkeypatch, argv, tty) is progress


def test_progress_and_no_progress_contradict(monkeypatch, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "--progress", "--no-progress", "--seeds", "1"])
    assert exc.value.code == 2 and "--progress and --no-progress" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["train", "reproduce", "bench", "render", "tune"])
def test_every_command_with_a_bar_takes_progress(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "--progress" in capsys.readouterr().out
