"""``vfl render``: writes a small GIF that reads back, with a JSON summary; clear errors."""

from __future__ import annotations

import argparse
import importlib.util
import json

import imageio.v3 as iio
import numpy as np
import pytest

from agents import cli
from agents.cli import render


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


def test_vfl_render_png_and_env_settings(tmp_path, capsys):
    out, summary = tmp_path / "still.png", tmp_path / "still.json"
    assert main(["render", "--steps", "3", "--set", "noise_std=2.0", "--set", "dropout=0.5",
                 "--out", str(out), "--json", str(summary), "--no-progress"]) == 0
    assert iio.imread(out).shape == (480, 640, 3)
    assert "(1 frame: the last, after 3 steps," in capsys.readouterr().out
    assert json.loads(summary.read_text())["frames"] == 1


def test_vfl_render_reports_bad_requests(tmp_path, capsys):
    bad = [(["--out", str(tmp_path / "x.avi")], "--out must end in"),
           (["--policy", "nope", "--out", str(tmp_path / "x.gif")], "policy must be one of"),
           (["--set", "xi=3", "--out", str(tmp_path / "x.gif")], "xi must be"),
           (["--set", "noise_std", "--out", str(tmp_path / "x.gif")], "--set takes KEY=VALUE.*'noise_std'"),
           (["--set", "dropout=0.1", "--set", "dropout=0.2", "--out", str(tmp_path / "x.gif")],
            "--set gives 'dropout' twice"),
           (["--set", "maneuver=weave", "--out", str(tmp_path / "x.gif")],
            "give the leader's maneuver as --maneuver"),
           (["--maneuver", "zig", "--out", str(tmp_path / "x.gif")], "maneuver must be one of"),
           (["--maneuver", "no_such_module_here:fn", "--out", str(tmp_path / "x.gif")],
            "no module 'no_such_module_here' on sys.path or in the current folder"),
           (["--agent", "follower_2", "--n-followers", "2", "--out", str(tmp_path / "x.gif")],
            r"--agent must be one of follower_0 \.\. follower_1 or an index 0\.\.1 \(with 2 followers\), "
            "got 'follower_2'"),
           (["--agent", "1", "--out", str(tmp_path / "x.gif")], "--agent must be follower_0 or 0"),
           (["--agent", "leader", "--n-followers", "3", "--out", str(tmp_path / "x.gif")], "got 'leader'"),
           (["--set", "noise=2", "--out", str(tmp_path / "x.gif")],
            "--set noise=...: 'noise' is not an env config keyword; known: accel_max, actuator_tau, "
            "calibration_error, delta, desired"),
           (["--formation", "wedge", "--out", str(tmp_path / "x.gif")],
            "--formation wedge needs --n-followers > 1"),
           (["--set", "n_followers=2", "--out", str(tmp_path / "x.gif")],
            "give n_followers as --n-followers, not --set n_followers=...")]
    for args, message in bad:
        with pytest.raises(SystemExit, match=message) as exc:
            main(["render", "--steps", "2", *args])
        assert str(exc.value).startswith("vfl render: error: ") and "\n" not in str(exc.value)
    assert not list(tmp_path.iterdir())
    with pytest.raises(SystemExit):
        main(["render", "--size", "10x10"])
    capsys.readouterr()
    with pytest.raises(SystemExit):  # a frame is held in memory: the size is bounded
        main(["render", "--size", "20000x20000"])
    err = capsys.readouterr().err
    assert "at most 4096x4096" in err and "VFL_RENDER_MAX_SIDE" in err


def test_vfl_render_help_lists_the_policies_and_maneuvers(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    text = "".join(capsys.readouterr().out.split())  # argparse wraps lines at hyphens too
    for word in ("observer-tuned", "fl-full", "pretrained", "sb3:PATH", "module:factory", "NAME=SPEC",
                 "figure_eight", "module:function", "follower_0"):
        assert word in text


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is not None, reason="ffmpeg is installed")
def test_vfl_render_mp4_without_ffmpeg_says_what_to_install(tmp_path):
    with pytest.raises(SystemExit, match="pip install imageio-ffmpeg"):
        main(["render", "--steps", "2", "--out", str(tmp_path / "x.mp4")])


def test_vfl_render_without_out_on_a_headless_machine_says_to_give_out(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setattr(render, "_Runner", lambda *a, **k: pytest.fail("work started before the check"))
    with pytest.raises(SystemExit, match=r"cannot show a window: SDL_VIDEODRIVER=dummy .*give --out "
                                         r"FILE\.gif, FILE\.mp4 or FILE\.png"):
        main(["render", "--steps", "4"])


@pytest.mark.parametrize("environ,platform,headless", [
    ({}, "linux", True),
    ({"DISPLAY": ":0"}, "linux", False),
    ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", False),
    ({"DISPLAY": ":0", "SDL_VIDEODRIVER": "offscreen"}, "linux", True),
    ({}, "darwin", False),
    ({"SDL_VIDEODRIVER": "dummy"}, "win32", True),
])
def test_headless_reason(environ, platform, headless):
    assert (render.headless_reason(environ, platform) is not None) == headless


def test_vfl_render_without_out_shows_a_window(monkeypatch):
    monkeypatch.setattr(render, "headless_reason", lambda: None)  # SDL's dummy driver stands in
    assert main(["render", "--steps", "4", "--n-followers", "2", "--fps", "200", "--no-progress"]) == 0


def test_vfl_render_refuses_a_bad_agent_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setattr(render, "_Runner", lambda *a, **k: pytest.fail("work started before the check"))
    with pytest.raises(SystemExit, match="--agent must be one of follower_0 .. follower_2"):
        main(["render", "--n-followers", "3", "--agent", "3", "--out", str(tmp_path / "x.gif")])


def test_vfl_render_agent_by_name_or_index(tmp_path):
    def still(agent: str):
        out, summary = tmp_path / f"{agent}.png", tmp_path / f"{agent}.json"
        assert main(["render", "--steps", "3", "--n-followers", "3", "--agent", agent, "--out", str(out),
                     "--json", str(summary), "--no-progress"]) == 0
        return iio.imread(out), json.loads(summary.read_text())["agent"]

    by_name, name = still("follower_2")
    by_index, index = still("2")
    first, _ = still("follower_0")
    assert name == index == "follower_2"
    assert np.array_equal(by_name, by_index) and not np.array_equal(by_name, first)


def test_vfl_render_custom_maneuver_from_a_module(tmp_path, monkeypatch):
    (tmp_path / "my_leader.py").write_text(
        "CALLS = []\n\ndef zigzag(t):\n    CALLS.append(t)\n    return 0.4, (0.5 if int(t) % 2 else -0.5)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    summary = tmp_path / "run.json"
    assert main(["render", "--maneuver", "my_leader:zigzag", "--steps", "6", "--out", str(tmp_path / "z.gif"),
                 "--json", str(summary), "--no-progress"]) == 0
    import my_leader

    assert my_leader.CALLS  # the leader drove the user's maneuver
    assert json.loads(summary.read_text())["maneuver"] == "zigzag"


def test_vfl_render_marks_each_reset(tmp_path, capsys):
    out, summary = tmp_path / "resets.gif", tmp_path / "resets.json"
    assert main(["render", "--steps", "24", "--stride", "1", "--fps", "4", "--set", "max_steps=10",
                 "--size", "320x240", "--out", str(out), "--json", str(summary), "--no-progress"]) == 0
    info = json.loads(summary.read_text())
    assert info["episodes"] == 3
    assert [(r["step"], r["episode"], r["after"], r["frame"]) for r in info["resets"]] == [
        (10, 2, "time_limit", 11), (20, 3, "time_limit", 21)]
    assert "25 frames of 24 steps, 3 episodes" in capsys.readouterr().out
    frames = iio.imread(out, index=None)
    from vfl_env.render import make_layout, style

    u = make_layout(320, 240).unit  # the banner: a band from 46 to 70 design pixels down the world view
    band = (slice(int(48 * u), int(68 * u)), slice(2, 20))  # its left end (the text is centred)
    marked = [bool((np.abs(f[band].astype(int).mean(axis=(0, 1)) - style.BANNER) < 20).all()) for f in frames]
    # about one second of playback (4 frames at --fps 4) after each reset, and nowhere else
    assert marked == [False] * 11 + [True] * 4 + [False] * 6 + [True] * 4


def test_vfl_render_a_policy_that_breaks_the_protocol_is_one_line(tmp_path, monkeypatch):
    """A policy answering one row for a batch: one line naming the step and the shapes, no GIF."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad_row.py").write_text(
        "import numpy as np\n"
        "def make(env):\n"
        "    class P:\n"
        "        def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "            return np.zeros(2), state\n"
        "    return P()\n")
    with pytest.raises(SystemExit) as exc:
        main(["render", "--policy", "mine=./bad_row.py:make", "--steps", "5", "--out", "x.gif",
              "--no-progress"])
    message = str(exc.value)
    assert message.startswith("vfl render: error: at step 1: policy 'mine' returned actions of shape (2,)")
    assert "\n" not in message and not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("n_followers,resets,error", [
    (1, [(54, 2, "lost_sight"), (119, 3, "lost_sight"), (180, 4, "lost_sight"), (236, 5, "lost_sight"),
         (283, 6, "lost_sight"), (335, 7, "lost_sight"), (397, 8, "lost_sight")], 1.4494330813239702),
    (2, [(45, 2, "collision"), (110, 3, "lost_sight"), (168, 4, "lost_sight"), (216, 5, "lost_sight"),
         (263, 6, "lost_sight")], 0.9586682376343201),
])
def test_vfl_render_runs_as_before_the_batched_rollout(tmp_path, n_followers, resets, error):
    """The random policy through its resets: the episodes, their ends and the mean error recorded by
    the per-step loop ``vfl render`` had before it ran on agents.common.rollout (whose GIFs of these
    runs were byte-identical), so an env reset step never counts as a step nor asks the policy."""
    summary = tmp_path / "run.json"
    steps = 400 if n_followers == 1 else 300
    assert main(["render", "--policy", "random", "--steps", str(steps), "--n-followers", str(n_followers),
                 "--size", "160x160", "--out", str(tmp_path / "last.png"), "--json", str(summary),
                 "--no-progress"]) == 0
    info = json.loads(summary.read_text())
    assert [(r["step"], r["episode"], r["after"]) for r in info["resets"]] == resets
    assert info["episodes"] == len(resets) + 1 and info["mean_formation_error"] == error
