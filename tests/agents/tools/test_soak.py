"""The soak script in small: every setting kind runs, its checks hold, its outputs are written."""

from __future__ import annotations

import json

import pytest

from agents.cli import main as vfl
from agents.tools import soak


def test_small_soak_covers_every_setting_and_passes(tmp_path):
    # 12 chunks cycle through start x controller x env kind
    summary = soak.run_soak(steps=12 * 8 * 40, out=tmp_path, num_envs=8, chunk=40, seed=3,
                            log=lambda *a: None)
    assert summary["env_steps"] >= 12 * 8 * 40
    assert summary["ok"], {k: v for k, v in summary.items() if k != "per_chunk"}
    assert summary["max_drift"] <= soak.DRIFT_TOL
    chunks = summary["per_chunk"]
    combos = {(c["start"], c["controller"], c["kind"]) for c in chunks}
    assert len(combos) == 12
    on_disk = json.loads((tmp_path / "soak.json").read_text())
    assert on_disk["env_steps"] == summary["env_steps"]
    png = (tmp_path / "soak.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_soak_drift_check_can_fail(monkeypatch, tmp_path):
    """A relative state that disagrees with the poses is reported, and the run is not ok."""
    real = soak.relative_state

    def skewed(leader, follower, delta):
        return real(leader, follower, delta) + 1e-6

    monkeypatch.setattr(soak, "relative_state", skewed)
    summary = soak.run_soak(steps=200, out=tmp_path, num_envs=4, chunk=50, log=lambda *a: None)
    assert not summary["ok"] and summary["max_drift"] == pytest.approx(1e-6, rel=1e-3)


def test_controllers_stay_finite_over_a_whole_blind_episode(tmp_path):
    """dropout 0.9: most steps see nothing; both controllers still give finite actions."""
    for controller in soak.CONTROLLERS:
        s = {"controller": controller, "kind": "vector", "start": "near_r_max", "maneuver": "weave",
             "noise_std": 1.0, "dropout": 0.9, "sensing": "pose"}
        rec = soak._chunk(s, num_envs=4, steps=60, seed=1)
        assert rec["bad_controller"] == 0 and rec["nonfinite"] == 0
        assert rec["streak"] >= 10


def test_soak_refuses_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="steps"):
        soak.run_soak(steps=0, out=tmp_path)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(SystemExit):
        vfl(["soak", "--steps", "10", "--out", str(f)])
    with pytest.raises(SystemExit):
        vfl(["soak", "--steps", "10", "--seed", "-1", "--out", str(tmp_path)])
