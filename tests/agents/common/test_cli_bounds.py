"""Sizes and durations a user gives are bounded before any work, each bound named with the variable
that lifts it: vfl evaluate's recorded series (VFL_EVAL_MAX_MB), vfl bench's --seconds
(VFL_BENCH_MAX_SECONDS) and --repeats."""

import pytest

from agents.cli import main as cli


def _never(*_args, **_kwargs):
    raise AssertionError("the work started before the bounds were checked")


@pytest.mark.parametrize("argv, message", [
    (["--max-steps", "100000000"], r"160 rows \(seeds x maneuvers x slots x noise levels x followers\) "
                                   r"x --max-steps 100000000 would record 1464844 MiB per policy; at most "
                                   r"4096 MiB"),
    (["--dt", "1e-6"], r"160 rows .* x 30 s / dt = 30000000 steps would record 439453 MiB per policy"),
    (["--seeds", "100000"], r"3200000 rows .* x 30 s / dt = 600 steps would record 176074 MiB"),
])
def test_evaluate_bounds_what_it_records(monkeypatch, argv, message):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    with pytest.raises(SystemExit, match=f"^vfl evaluate: {message}"):
        cli(["evaluate", "--policies", "fl-speed", *argv])


def test_evaluate_bound_is_lifted_by_its_variable(monkeypatch):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    monkeypatch.setenv("VFL_EVAL_MAX_MB", "2000000")
    with pytest.raises(AssertionError, match="the work started"):
        cli(["evaluate", "--policies", "fl-speed", "--max-steps", "100000000"])
    monkeypatch.setenv("VFL_EVAL_MAX_MB", "lots")
    with pytest.raises(SystemExit, match="VFL_EVAL_MAX_MB must be a number > 0, got 'lots'"):
        cli(["evaluate", "--policies", "fl-speed"])


@pytest.mark.parametrize("argv, message", [
    (["--seconds", "1e6"], r"--seconds must be at most 600 s per timed run .*VFL_BENCH_MAX_SECONDS lifts"),
    (["--repeats", "1000"], r"--repeats must be at most 100 .*got 1000"),
])
def test_bench_bounds_its_durations(monkeypatch, argv, message):
    import agents.tools.bench

    monkeypatch.setattr(agents.tools.bench, "run_bench", _never)
    with pytest.raises(SystemExit, match=f"^vfl bench: error: {message}"):
        cli(["bench", *argv])
    monkeypatch.setenv("VFL_BENCH_MAX_SECONDS", "2000000")
    if argv[0] == "--seconds":
        with pytest.raises(AssertionError, match="the work started"):
            cli(["bench", *argv])
