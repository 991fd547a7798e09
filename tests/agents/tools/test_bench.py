"""vfl bench: rows, peers, ratios, JSON, plot and argument checks (behaviour, not timings)."""

import json

import pytest

import agents.tools.bench as bench
from agents.cli import main
from agents.tools.bench_report import markdown, ratios

TINY = {"vector_batches": (1, 4), "peer_batch": 4, "formation": (2, 3), "sweep": [(1, 3), (2, 1)],
        "n_followers": 3}


def test_every_env_kind_and_peer_has_a_row_and_peers_a_ratio():
    data = bench.run_bench(seconds=0.005, repeats=1, ppo_steps=0, **TINY)
    keys = [r["key"] for r in data["rows"]]
    assert keys[:1] == ["single"]
    for key in ("pettingzoo/N=3", "vector/B=1", "vector/B=4", "formation_vector/2x3", "formation_vector/1x3",
                "formation_vector/2x1"):
        assert key in keys
    installed = [p for p in bench.PEERS if bench.peer_available(p)]
    assert len([r for r in data["rows"] if r["peer_of"]]) == len(installed)
    assert {r["ours"] for r in data["ratios"]} <= set(keys)
    rate = {r["key"]: r["agent_steps_per_s"] for r in data["rows"]}
    for r in data["ratios"]:
        assert r["ratio"] == pytest.approx(rate[r["ours"]] / rate[r["peer"]])
    for r in data["rows"]:
        assert r["agent_steps_per_s"] > 0
        assert r["us_per_agent_step"] == pytest.approx(1e6 / r["agent_steps_per_s"])
        assert all(run["agent_steps"] > 0 for run in r["runs"])
    # every run here is far under 0.2 s: each is flagged, in the data and in the table
    assert len(data["warnings"]) == len(data["rows"]) and all(r["too_short"] for r in data["rows"])
    table = markdown(data)
    assert "| single *" in table and "Warning (*)" in table and data["machine"]["cpu"] in table
    json.loads(json.dumps(data))


TINY_JOB = {"policies": ["fl-speed", "observer"], "maneuvers": ["paper"], "slots": [(1.5, 1.0)],
            "seeds": [0, 1], "noise_levels": [0.0], "max_steps": 20}


def test_the_main_job_and_the_thread_scaling_are_reported():
    """On a tiny budget: the main job's fields per worker count, the kernel's per thread count, and
    their tables (what is measured, not how fast)."""
    threads = (1, 2) if bench.max_threads() >= 2 else ()
    data = bench.run_bench(seconds=0.005, repeats=1, ppo_steps=0, peers=(), evaluate=TINY_JOB,
                           evaluate_repeats=2, threads=threads, **TINY)
    job = data["main_job"]
    assert job["preset"] == "custom" and job["rows"] == 4 and 0 < job["agent_steps"] <= 4 * 20
    assert [r["workers"] for r in job["runs"]] == list(dict.fromkeys([1, job["cores"]]))
    for r in job["runs"]:
        assert len(r["seconds_runs"]) == 2 and all(t > 0 for t in r["seconds_runs"])
        assert r["seconds"] == pytest.approx(sum(r["seconds_runs"]) / 2)  # the median of two
        assert r["rows_per_s"] == pytest.approx(4 / r["seconds"])
        assert r["agent_steps_per_s"] == pytest.approx(job["agent_steps"] / r["seconds"])
    assert len(job["speedup_runs"]) == 2 and job["speedup"] > 0 and job["warmup_s"] > 0
    table = markdown(data)
    assert "| main job | workers | rows |" in table and "| custom | 1 | 4 |" in table
    assert data["settings"]["evaluate"] == "custom" and data["settings"]["threads"] == list(threads)
    if not threads:
        assert data["thread_scaling"] is None
        return
    scaling = data["thread_scaling"]
    assert scaling["size"] == [2, 3] and scaling["base_threads"] == 1
    one, two = scaling["rows"]
    assert (one["threads"], two["threads"]) == (1, 2) and one["ratio"] == 1.0
    assert one["threads_used"] == [1] and two["threads_used"] == [2] and not scaling["warnings"]
    assert two["ratio"] == pytest.approx(two["agent_steps_per_s"] / one["agent_steps_per_s"])
    # flagged exactly when its shortest run is under the trusted time (a tiny budget usually is; on a
    # loaded machine it may not be, so the flag is checked against the run's own time, not assumed)
    for r in (one, two):
        assert r["runs"][0]["agent_steps"] > 0
        assert r["too_short"] == (min(run["seconds"] for run in r["runs"]) < bench.MIN_TRUSTED_S)
    flag = " *" if two["too_short"] else ""  # the table marks the row its flag marks
    assert f"| 2x3{flag} | 2 |" in table and "VFL_ENV_THREADS" in table
    json.loads(json.dumps(data))


def test_the_main_job_presets_and_bad_settings():
    assert bench.EVALUATE_PRESETS["default"] == {}  # vfl evaluate's own defaults
    assert bench.EVALUATE_PRESETS["one-seed"] == {"seeds": (0,), "noise_levels": (0.0,)}
    with pytest.raises(ValueError, match="evaluate must be one of"):
        bench.run_bench(evaluate="everything")
    with pytest.raises(ValueError, match="repeats must be an integer >= 1"):
        bench.main_job(TINY_JOB, repeats=0)
    with pytest.raises(ValueError, match="threads must be integers in 1.."):
        bench.thread_scaling((2, 3), (0, 1))


def test_a_missing_peer_is_reported_and_not_timed(monkeypatch):
    monkeypatch.setattr(bench, "peer_available", lambda name: name != "vmas")
    data = bench.run_bench(seconds=0.002, repeats=1, ppo_steps=0, peers=("vmas", "pendulum"), **TINY)
    assert data["missing_peers"] == ["vmas"]
    assert not any("vmas" in r["key"] for r in data["rows"])
    assert "Missing peers (not installed, not timed): vmas." in markdown(data)


def test_pairs_are_interleaved_and_medians_taken():
    order = []

    def case(key, peer_of=None):
        def build():
            def step():
                order.append(key)
                return 2
            return step
        return bench.Case(key, key, 1, 2, build, peer_of=peer_of)

    results = bench.run_cases([case("ours"), case("peer", peer_of="ours")], seconds=0.001, repeats=3,
                              warmup=0)
    timed = order[-sum(r.calls for r in results) * 3:]
    first_round = timed[: results[0].calls + results[1].calls]
    assert first_round == ["ours"] * results[0].calls + ["peer"] * results[1].calls
    assert all(len(r.runs) == 3 for r in results)
    r = results[0]
    rates = sorted(x["agent_steps"] / x["seconds"] for x in r.runs)
    assert r.rate == rates[1]


def test_ratios_known_answer():
    rows = [{"key": "a", "peer_of": None, "agent_steps_per_s": 300.0},
            {"key": "p", "peer_of": "a", "agent_steps_per_s": 100.0}]
    ppo = [{"key": "ppo/vector", "peer_of": None, "frames_per_s": 50.0},
           {"key": "ppo/Pendulum-v1", "peer_of": "ppo/vector", "frames_per_s": 200.0}]
    assert [r["ratio"] for r in ratios(rows, ppo)] == [3.0, 0.25]


def test_cli_writes_json_table_and_plot(tmp_path, capsys):
    out, png, md = tmp_path / "bench.json", tmp_path / "cost.png", tmp_path / "table.md"
    argv = ["bench", "--seconds", "0.002", "--vector-batches", "1,4", "--peer-batch", "4",
            "--formation", "2x3", "--sweep", "1x3,4x3", "--n-followers", "2", "--peers", "pendulum,cartpole",
            "--ppo-steps", "16",
            "--ppo-envs", "4", "--no-progress", "--json", str(out), "--plot", str(png), "--table", str(md),
            "--evaluate", "none", "--threads", ""]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["main_job"] is None and data["thread_scaling"] is None  # both skipped
    assert {p["key"] for p in data["ppo"]} == {"ppo/vector", "ppo/formation_vector", "ppo/Pendulum-v1"}
    assert all(p["frames_per_s"] > 0 and len(p["frames_per_s_runs"]) == 3 for p in data["ppo"])
    peers = {"peer/Pendulum-v1", "peer/CartPole-v1/B=4", "ppo/Pendulum-v1"}
    assert {r["peer"] for r in data["ratios"]} == peers
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr()
    assert md.read_text() == printed.out and "| vector *" in printed.out and "warning:" in printed.err
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary files left


@pytest.mark.parametrize("args,message", [
    (["--seconds", "0"], "--seconds must be a finite number > 0"),
    (["--seconds", "nan"], "--seconds must be a finite number > 0"),
    (["--repeats", "2"], "--repeats must be >= 3"),
    (["--vector-batches", "1,x"], "--vector-batches must be comma-separated integers >= 1"),
    (["--vector-batches", "0"], "--vector-batches must be comma-separated integers >= 1"),
    (["--formation", "1024"], "--formation sizes must look like BxN"),
    (["--sweep", "4x0"], "--sweep sizes must look like BxN"),
    (["--peers", "pendulum,gym"], "--peers must be a comma-separated subset"),
    (["--ppo-steps", "-1"], "--ppo-steps must be >= 0"),
    (["--ppo-steps", "4"], "--ppo-steps must be 0 or >= 2"),
    (["--dropout", "1"], "--dropout must be in"),
    (["--noise-std", "-1"], "--noise-std must be"),
    (["--n-followers", "0"], "--n-followers must be >= 1"),
    (["--json", __file__ + "/x.json"], "is a file, not a folder"),
    (["--plot", "out.jpg"], "--plot must end in .png"),
    (["--evaluate-repeats", "0"], "--evaluate-repeats must be >= 1"),
    (["--threads", "1"], "--threads must be '' or at least two"),
    (["--threads", "1,x"], "--threads must be '' or at least two"),
    (["--threads", "0,1"], "--threads must be '' or at least two"),
    (["--threads", "1,100000"], "--threads must be '' or at least two"),
    (["--evaluate", "all"], "--evaluate must be one of default, one-seed, none"),
])
def test_cli_refuses_bad_arguments_before_any_work(args, message, monkeypatch):
    monkeypatch.setattr(bench, "run_bench", lambda **kw: pytest.fail("work started before validation"))
    with pytest.raises(SystemExit, match=message):
        main(["bench", *args])


def test_cli_refuses_a_directory_as_output(tmp_path):
    with pytest.raises(SystemExit, match="is a folder; give a file path"):
        main(["bench", "--json", str(tmp_path)])


def _row(key, rates, peer_of=None):
    runs = [{"agent_steps": 100 * r, "seconds": 100.0} for r in rates]  # rate r in each repeat
    return {"key": key, "kind": key, "batch": 1, "agents": 1, "peer_of": peer_of, "too_short": False,
            "runs": runs, "agent_steps_per_s": sorted(rates)[len(rates) // 2],
            "us_per_agent_step": 1e6 / sorted(rates)[len(rates) // 2]}


def _data(rows, ppo=(), repeats=3):
    from agents.tools.bench_report import machine

    return {"machine": machine(), "settings": {"repeats": repeats, "seconds": 1.0, "min_trusted_s": 0.2},
            "rows": rows, "ratios": ratios(rows, list(ppo)), "ppo": list(ppo), "missing_peers": [],
            "warnings": []}


def test_the_table_shows_each_rates_spread_and_each_ratios_range_over_repeats():
    from agents.tools.bench_report import spread, variation

    rows = [_row("ours", [90.0, 100.0, 120.0]), _row("peer", [50.0, 50.0, 40.0], peer_of="ours")]
    data = _data(rows)
    (r,) = data["ratios"]
    assert r["ratio"] == pytest.approx(2.0) and r["ratio_runs"] == pytest.approx([1.8, 2.0, 3.0])
    assert spread([90.0, 100.0, 120.0]) == pytest.approx(0.3) and spread([1.0]) is None
    v = variation(data)
    assert v["spread_max"] == pytest.approx(0.3) and v["spread_max_case"] == "ours"
    assert v["ratio_spread_max"] == pytest.approx(0.6)
    table = markdown(data)
    assert "| ours | 1 | 1 | 100 | 30 % | 1e+04 | peer | 50 | 20 % | 2.00x | 1.80-3.00x |" in table
    assert ("over the 3 repeats of this run, a case's rate spread (max - min over median, the spread "
            "columns) by 25 % in the median case and by 30 % at most (ours); an ours / peer ratio moved by "
            "up to 60 %" in table)
    assert "1 repeats" not in markdown(_data(rows, repeats=1)) and "1 interleaved repeat " in markdown(
        _data(rows, repeats=1))


def test_against_an_earlier_run_compares_the_peers_only(tmp_path):
    from agents.tools.bench_report import against

    now = _data([_row("ours", [100.0] * 3), _row("peer", [45.0] * 3, peer_of="ours")])
    then = _data([_row("ours", [300.0] * 3), _row("peer", [50.0] * 3, peer_of="ours")])
    c = against(now, then, "docs/bench/results.json")
    assert c["peers"] == 1 and c["change"] == {"peer": pytest.approx(-0.1)}
    now["against"] = c
    assert ("Between runs: the 1 peer timed both here and in docs/bench/results.json" in markdown(now)
            and "changed by 10 % in the median and by 10 % at most (peer)" in markdown(now))
    assert against(now, _data([_row("other", [1.0] * 3)]), "x") is None
    assert c["differences"] == [] and "differ in more than the load" not in markdown(now)
    then["machine"] = {**then["machine"], "cores": 8,
                       "versions": {**then["machine"].get("versions", {}), "gymnasium": "0.0-other"}}
    now["against"] = against(now, then, "old.json")
    text = markdown(now)
    assert "The two runs differ in more than the load: cores" in text and "gymnasium" in text


def test_cli_against_refuses_what_is_not_a_bench_json(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "run_bench", lambda **kw: pytest.fail("work started before validation"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"rows": 3}')
    with pytest.raises(SystemExit, match="--against must be the JSON of a vfl bench run"):
        main(["bench", "--against", str(bad)])
    with pytest.raises(SystemExit, match="--against must be the JSON of a vfl bench run"):
        main(["bench", "--against", str(tmp_path / "missing.json")])
