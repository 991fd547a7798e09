import json

from agents.bench import markdown, run_bench
from agents.cli import main


def test_bench_times_every_peer():
    rows = run_bench(num_envs=4, n_followers=3, steps=200, noise_std=1.0)
    assert [r.name for r in rows] == ["single", "sync", "vector", "parallel"]
    assert all(r.steps > 0 and r.seconds > 0 for r in rows)
    assert "vs sync" in markdown(rows)


def test_bench_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--num-envs", "4", "--n-followers", "2", "--steps", "100", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {d["name"] for d in data} == {"single", "sync", "vector", "parallel"}
    assert "| vector |" in capsys.readouterr().out
