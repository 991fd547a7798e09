"""vfl render's bounds (agents/cli/render.py): steps, frames in memory, finite lengths, 63-bit seeds,
each refused before the run with the variable that lifts it."""

import pytest

from agents.cli import main


@pytest.fixture(name="no_run")
def _no_run(monkeypatch):
    import agents.cli.render as render

    def never(*_args, **_kwargs):
        raise AssertionError("the run started before its length was checked")

    monkeypatch.setattr(render._Runner, "run", never)


@pytest.mark.parametrize("argv, message", [
    (["--seconds", "1e9"], r"--seconds 1e\+09 is 20000000000 steps of dt = 0.05 s; vfl render runs at "
                           r"most 1000000 steps \(the environment variable VFL_RENDER_MAX_STEPS lifts "
                           r"the limit\)"),
    (["--steps", "2000000"], "--steps 2000000 is 2000000 steps .* at most 1000000 steps"),
    (["--seconds", "600"], r"--seconds 600 keeps 6002 frames of 640x480 in memory \(5275 MiB, one in "
                           r"--stride 2 steps\); at most 1024 MiB \(the environment variable "
                           r"VFL_RENDER_MAX_MB lifts"),
])
def test_a_run_past_a_bound_is_refused_before_it_starts(tmp_path, no_run, argv, message):
    with pytest.raises(SystemExit, match=f"^vfl render: error: {message}"):
        main(["render", "--out", str(tmp_path / "x.gif"), "--no-progress", *argv])
    assert not list(tmp_path.iterdir())


def test_the_bounds_are_lifted_by_their_variables(tmp_path, no_run, monkeypatch):
    monkeypatch.setenv("VFL_RENDER_MAX_MB", "8000")
    with pytest.raises(AssertionError, match="the run started"):  # past the checks: the run would start
        main(["render", "--out", str(tmp_path / "x.gif"), "--no-progress", "--seconds", "600"])
    with pytest.raises(AssertionError, match="the run started"):  # a .png keeps one frame
        main(["render", "--out", str(tmp_path / "x.png"), "--no-progress", "--seconds", "40000"])
    monkeypatch.setenv("VFL_RENDER_MAX_STEPS", "many")
    with pytest.raises(SystemExit, match="VFL_RENDER_MAX_STEPS must be an integer >= 1, got 'many'"):
        main(["render", "--out", str(tmp_path / "x.gif"), "--no-progress"])


@pytest.mark.parametrize("argv, message", [
    (["--seconds", "inf"], "must be a finite number > 0, got 'inf'"),
    (["--seconds", "nan"], "must be > 0, got 'nan'"),
    (["--fps", "inf"], "must be a finite number > 0, got 'inf'"),
])
def test_lengths_must_be_finite(tmp_path, argv, message, capsys):
    with pytest.raises(SystemExit):
        main(["render", "--out", str(tmp_path / "x.gif"), *argv])
    assert message in capsys.readouterr().err


def test_a_seed_past_63_bits_is_refused_before_any_work(tmp_path, no_run):
    with pytest.raises(SystemExit, match=r"^vfl render: error: --seed must be an integer in "
                                         r"\[0, 2\*\*63 - 1\]"):
        main(["render", "--out", str(tmp_path / "x.gif"), "--seed", str(2**64)])


@pytest.mark.parametrize("argv, message", [
    (["--fps", "1e-300"], r"playback must be 0.01 to 1000 frames per second .*got 1e-300 \(--fps\)$"),
    (["--fps", "5000"], r"playback .*got 5000 \(--fps\)$"),
    (["--stride", "100000", "--steps", "10"], r"playback .*got 0.0002 \(1 / \(dt \* --stride\) with "
                                              r"dt = 0.05 s, --stride 100000\)$"),
])
def test_playback_rate_is_bounded_before_the_run(tmp_path, no_run, argv, message):
    with pytest.raises(SystemExit, match=f"^vfl render: error: {message}"):
        main(["render", "--out", str(tmp_path / "x.gif"), "--no-progress", *argv])
