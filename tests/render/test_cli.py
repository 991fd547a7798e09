"""``vfl render``: writes a small GIF that reads back, with a JSON summary; clear errors."""

from __future__ import annotations

import argparse
import importlib.util
import json

import imageio.v3 as iio
import numpy as np
import pytest

from agents import cli
from agents.commands import render


def main(argv: list[str]) -> int:
    """``vfl render ...`` through its own subparser (independent of the other subcommands)."""
    parser = argparse.ArgumentParser(prog="vfl")
    render.add_parser(parser.add_subparsers(dest="command", required=True))
    return render.run(parser.parse_args(argv))


def test_render_is_a_vfl_subcommand():
    assert cli.COMMANDS["render"] == "render"


@pytest.mark.parametrize("n_followers", [1, 3])
def test_vfl_render_writes_a_gif_with_several_frames(tmp_path, n_followers):
    out, summary = tmp_path / "run.gif", tmp_path / "run.json"
    code = main(["render", "--steps", "8", "--stride", "2", "--size", "320x240", "--seed", "1",
                 "--n-followers", str(n_followers), "--maneuver", "weave", "--out", str(out),
                 "--json", str(summary), "--no-progress"])
    assert code == 0
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 5 and frames.shape[1:3] == (240, 320)  # steps 0, 2, 4, 6, 8
    assert not np.array_equal(frames[0], frames[-1])
    assert out.stat().st_size < 300_000
    info = json.loads(summary.read_text())
    assert info["frames"] == 5 and info["steps"] == 8 and info["n_followers"] == n_followers
    assert info["fps"] == pytest.approx(10.0)


def test_vfl_render_png_and_env_settings(tmp_path):
    out = tmp_path / "still.png"
    assert main(["render", "--steps", "3", "--set", "noise_std=2.0", "--set", "dropout=0.5",
                 "--out", str(out), "--no-progress"]) == 0
    assert iio.imread(out).shape == (480, 640, 3)


def test_vfl_render_reports_bad_requests(tmp_path, capsys):
    assert main(["render", "--steps", "2", "--out", str(tmp_path / "x.avi")]) == 2
    assert "--out must end in" in capsys.readouterr().out
    assert main(["render", "--steps", "2", "--policy", "nope", "--out", str(tmp_path / "x.gif")]) == 2
    assert "policy" in capsys.readouterr().out
    assert main(["render", "--steps", "2", "--set", "xi=3", "--out", str(tmp_path / "x.gif")]) == 2
    assert "xi must be" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["render", "--size", "10x10"])
    capsys.readouterr()
    with pytest.raises(SystemExit):  # a frame is held in memory: the size is bounded
        main(["render", "--size", "20000x20000"])
    err = capsys.readouterr().err
    assert "at most 4096x4096" in err and "VFL_RENDER_MAX_SIDE" in err


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is not None, reason="ffmpeg is installed")
def test_vfl_render_mp4_without_ffmpeg_says_what_to_install(tmp_path, capsys):
    assert main(["render", "--steps", "2", "--out", str(tmp_path / "x.mp4")]) == 2
    assert "pip install imageio-ffmpeg" in capsys.readouterr().out


def test_vfl_render_without_out_shows_a_window():
    assert main(["render", "--steps", "4", "--n-followers", "2", "--fps", "200", "--no-progress"]) == 0
