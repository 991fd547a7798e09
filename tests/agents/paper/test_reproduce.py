"""``vfl reproduce`` end to end (short)."""

from __future__ import annotations

import json

from agents.cli import main


def test_reproduce_writes_figures_table_and_json(tmp_path, capsys):
    out, js = tmp_path / "out", tmp_path / "r.json"
    code = main(["reproduce", "--out", str(out), "--json", str(js), "--seconds", "16", "--dt", "0.05",
                 "--only", "sec5", "--no-progress"])
    assert code == 0
    for name in ("fig3_errors.png", "fig4_trajectories.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 200_000
    table = (out / "README.md").read_text()
    assert "| Controller 2, observer + linear | `observer` |" in table
    payload = json.loads(js.read_text())
    assert set(payload["runs"]) == {"fl-full", "fl-speed", "fl-none", "observer"}
    for run in payload["runs"].values():
        assert run["steps"] == 320 and run["end_reason"] == "truncated"
        keys = {"rms_error", "peak_error_turn", "final_error", "settling_time", "peak_v", "peak_w"}
        assert keys <= set(run)
    assert payload["provenance"]["command"] and "numpy" in payload["provenance"]["packages"]
    assert "observer" in capsys.readouterr().out


def test_reproduce_help():
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--help"])
    assert exc.value.code == 0
