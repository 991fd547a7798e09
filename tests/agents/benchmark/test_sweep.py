"""vfl evaluate --sweep (agents.benchmark.sweep): parsing and refusals before any work, common random
numbers across levels, one tiny sweep end to end through the CLI, the compensating baseline specs."""

import json

import numpy as np
import pytest

from agents.benchmark.harness import run
from agents.benchmark.sweep import (
    GRID_KEYWORDS,
    check_sweeps,
    parse_sweep,
    parse_sweeps,
    run_sweeps,
    sweepable_keywords,
)
from agents.cli import main as cli
from vfl_env import make_config


def _has_gap() -> bool:
    try:
        make_config(latency_steps=1)
    except TypeError:
        return False
    return True


#: the reality-gap keywords are being added to vfl_env on branch gap (issue 19); these tests run once
#: they are there (the lead unskips nothing: they turn on by themselves)
needs_gap = pytest.mark.skipif(not _has_gap(), reason="the reality-gap env keywords (latency_steps, ...) are "
                               "not in vfl_env yet: vfl_env.make_config(latency_steps=1) raises TypeError")

SMALL = dict(maneuvers=["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)], max_steps=25,
             progress=False)


def _never(*args, **kwargs):
    raise AssertionError("the run started although its input was refused")


# ----------------------------------------------------------------------------------- parsing
def test_levels_are_numbers_or_tuples_as_written():
    s = parse_sweep("dt=0.05,0.1,1e-1")
    assert (s.name, s.levels, s.labels, s.numeric) == ("dt", (0.05, 0.1, 0.1), ("0.05", "0.1", "1e-1"), True)
    assert parse_sweep("v_max=2, 1").levels == (2, 1) and isinstance(parse_sweep("v_max=2").levels[0], int)
    s = parse_sweep("start_spread=0.4:0.4:0.3,0:0:0")
    assert s.levels == ((0.4, 0.4, 0.3), (0, 0, 0)) and not s.numeric
    assert s.text == "start_spread=0.4:0.4:0.3,0:0:0"


def test_sweepable_keywords_are_the_numeric_env_keywords_outside_the_grid():
    known = sweepable_keywords()
    assert {"dt", "dropout", "v_max", "xi", "delta", "start_spread", "error_scale"} <= set(known)
    assert not set(known) & set(GRID_KEYWORDS)
    assert not {"maneuver", "sensing", "max_steps", "render_mode", "formation"} & set(known)


@pytest.mark.parametrize("text, message", [
    ("dt", r"--sweep takes NAME=V1,V2,\.\.\. \(levels separated by ','.*got 'dt'"),
    ("=1,2", r"--sweep takes NAME=V1,V2.*got '=1,2'"),
    ("bogus=1,2", r"--sweep 'bogus=1,2': 'bogus' is not an env config keyword; sweepable keywords: xi, .*dt"),
    ("noise_std=0,1", r"'noise_std' is an axis of the scenario grid \(set it with --noise\); sweepable "),
    ("desired=1:1", r"'desired' is an axis of the scenario grid \(set it with --slots\)"),
    ("sensing=pose", r"'sensing' is not a numeric env keyword; sweepable keywords: "),
    ("dt=", r"--sweep 'dt=': no levels; give at least one, as NAME=V1,V2"),
    ("dt=0.05,abc", r"--sweep 'dt=0.05,abc': level 'abc' is not a number \(a level is a number, or for a "
                    r"tuple keyword its components joined by ':', e.g. 0.1:0.05\)"),
    ("dt=0.05,,0.1", r"level '' is not a number"),
])
def test_parse_refusals_name_the_flag_the_value_and_what_is_allowed(text, message):
    with pytest.raises(ValueError, match=message):
        parse_sweep(text)


def test_a_keyword_swept_twice_is_refused():
    with pytest.raises(ValueError, match=r"--sweep sweeps 'dt' twice \('dt=0.05' and 'dt=0.1'\); give each "
                                         "keyword once"):
        parse_sweeps(["dt=0.05", "v_max=1", "dt=0.1"])


@pytest.mark.parametrize("text, message", [
    ("dt=0.05,-1", r"--sweep 'dt=0.05,-1': level '-1': dt must be a finite number > 0 \(seconds\), got -1$"),
    ("dt=nan", r"level 'nan': dt must be a finite number > 0 \(seconds\), got nan"),
    ("dropout=0,1", r"level '1': dropout must be a probability in \[0, 1\), got 1"),
    ("start_spread=0.4", r"level '0.4': start_spread must be three finite numbers >= 0, got 0.4"),
    ("r_max=4,1.7", r"level '1.7': desired slot \(1.5, 1.0\) of follower 0 has separation 1.803"),
    ("dt=0.05,0.050", r"levels '0.05' and '0.050' are the same value \(0.05\); give each level once"),
    ("v_max=2,2.0", r"levels '2' and '2.0' are the same value"),
])
def test_every_level_is_checked_by_the_env_before_any_work(text, message):
    with pytest.raises(ValueError, match=message):
        check_sweeps([parse_sweep(text)])


def test_a_swept_keyword_the_run_also_sets_is_refused():
    with pytest.raises(ValueError, match=r"dt is also set to 0.1 for the whole run; give it either as a "):
        check_sweeps([parse_sweep("dt=0.05,0.2")], {"dt": 0.1})


@pytest.mark.parametrize("argv, message", [
    (["--sweep", "bogus=1"], r"^vfl evaluate: --sweep 'bogus=1': 'bogus' is not an env config keyword"),
    (["--sweep", "dt=0.05,-1"], r"^vfl evaluate: --sweep 'dt=0.05,-1': level '-1': dt must be a finite"),
    (["--sweep", "dt="], r"^vfl evaluate: --sweep 'dt=': no levels"),
    (["--sweep", "v_max=1,1.0"], r"^vfl evaluate: --sweep 'v_max=1,1.0': levels '1' and '1.0' are the same"),
    (["--sweep", "dt=0.1", "--sweep", "dt=0.2"], r"^vfl evaluate: --sweep sweeps 'dt' twice"),
    (["--sweep", "dt=0.1,0.2", "--dt", "0.05"], r"^vfl evaluate: --sweep 'dt=0.1,0.2': dt is also set to "),
    (["--sweep", "r_max=2.5", "--slots", "2.5,1.5"], r"level '2.5': desired slot \(2.5, 1.5\) of follower 0"),
    (["--sweep", "dt=0.1", "--compare", "observer"], r"^vfl evaluate: --compare/--against do not apply with "
                                                     r"--sweep"),
])
def test_the_cli_refuses_bad_sweeps_before_any_work(argv, message, monkeypatch):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    with pytest.raises(SystemExit, match=message):
        cli(["evaluate", "--policies", "observer", "fl-speed", "--no-progress", *argv])


# ------------------------------------------------------------------------ common random numbers
def _strip(records):
    return [{k: v for k, v in r.items() if k != "level"} for r in records]


def test_a_no_op_keyword_gives_identical_records_at_every_level():
    """error_scale only scales the reward, which no policy sees: every level must give the same
    episodes (the same seeds, leaders, starts and noise), for every policy."""
    result = run_sweeps(["observer", "fl-speed", "random"], sweeps=["error_scale=0.25,0.5,1"],
                        **{**SMALL, "seeds": [0, 1], "noise_levels": [0.0, 1.0]})
    records = result.records
    levels = [r["level"] for r in records]
    assert sorted(set(levels)) == [0.25, 0.5, 1] and {r["sweep"] for r in records} == {"error_scale"}
    per_level = [_strip([r for r in records if r["level"] == v]) for v in (0.25, 0.5, 1)]
    assert len(per_level[0]) == 3 * 2 * 2 and per_level[0] == per_level[1] == per_level[2]


def test_each_level_is_the_benchmark_with_that_keyword_and_the_nominal_run_is_shared_exactly():
    sweeps = ["dt=0.05,0.1", "v_max=2,1"]
    shared = run_sweeps(["observer", "fl-speed"], sweeps=sweeps, **SMALL)
    fresh = run_sweeps(["observer", "fl-speed"], sweeps=sweeps, share_nominal=False, **SMALL)
    assert shared.records == fresh.records
    assert shared.benches["dt"][0] is shared.benches["v_max"][0]  # dt=0.05 and v_max=2: the defaults
    direct = run(["observer", "fl-speed"], v_max=1, **SMALL)
    assert [r for r in fresh.records if r["sweep"] == "v_max" and r["level"] == 1] == [
        {"sweep": "v_max", "level": 1, **r} for r in direct.records]
    slow = [r for r in fresh.records if r["sweep"] == "v_max"]
    assert slow[0]["rms"] != slow[2]["rms"]  # the keyword does act


def test_tables_and_breaking_points():
    result = run_sweeps(["observer", "fl-speed"], sweeps=["v_max=2,0.5"],
                        **{**SMALL, "seeds": [0, 1], "max_steps": 200})
    rows = result.table("v_max")
    assert [(r["policy"], r["label"]) for r in rows] == [
        ("observer", "2"), ("fl-speed", "2"), ("observer", "0.5"), ("fl-speed", "0.5")]
    assert all(r["episodes"] == 2 and r["rms_lo"] <= r["rms"] <= r["rms_hi"] for r in rows)
    text = result.markdown("v_max")
    assert "| policy | noise (px) | v_max = 2 | v_max = 0.5 |" in text
    points = {r["policy"]: r for r in result.breaking_points()}
    for pol in ("observer", "fl-speed"):
        at = {r["label"]: r for r in rows if r["policy"] == pol}
        assert points[pol]["first_rms"] == at["2"]["rms"]
        assert points[pol]["doubles_at"] == ("0.5" if at["0.5"]["rms"] >= 2 * at["2"]["rms"] else None)
        assert points[pol]["lost_from"] == next((lab for lab in ("2", "0.5") if at[lab]["lost"]), None)
    for lab in ("2", "0.5"):  # the best: the fewest episodes lost, then the lowest mean RMS
        keys = {r["policy"]: (r["lost"], r["rms"]) for r in rows if r["label"] == lab}
        assert {p for p in points if lab in points[p]["best_at"]} == {
            p for p, k in keys.items() if k == min(keys.values())}
    assert "**observer**" in result.summary_sentences()


# ---------------------------------------------------------------------------------- end to end
def test_a_tiny_sweep_through_the_cli_writes_table_plot_and_json(tmp_path, monkeypatch, capsys):
    from PIL import Image

    monkeypatch.chdir(tmp_path)
    readme = tmp_path / "docs" / "README.md"
    readme.parent.mkdir()
    readme.write_text("# Robustness\n\n<!-- begin: robustness -->\n<!-- end: robustness -->\n")
    assert cli(["evaluate", "--policies", "observer", "fl-speed", "--maneuvers", "paper", "--slots", "1.5,1",
                "--seeds", "1", "--noise", "0", "1", "--max-steps", "20", "--sweep", "v_max=2,1", "--out",
                "out", "--json", "out.json", "--csv", "rec.csv", "--readme", str(readme), "--readme-section",
                "robustness", "--no-progress"]) == 0
    stdout = capsys.readouterr().out
    assert "### v_max" in stdout and "| policy | noise (px) | v_max = 2 | v_max = 1 |" in stdout
    assert "| observer | 1 | " in stdout and "Where each policy breaks" in stdout
    table = (tmp_path / "out" / "sweep_v_max.md").read_text()
    assert "| fl-speed | 0 | " in table and table in stdout
    with Image.open(tmp_path / "out" / "sweep_v_max.png") as image:
        assert image.format == "PNG" and image.size[0] > 2 * image.size[1]  # one panel per noise level
    data = json.loads((tmp_path / "out.json").read_text())
    assert [(s["name"], s["levels"]) for s in data["sweeps"]] == [("v_max", [2, 1])]
    assert {(r["sweep"], r["level"], r["noise_std"]) for r in data["records"]} == {
        ("v_max", lv, nz) for lv in (2, 1) for nz in (0.0, 1.0)}
    assert len(data["records"]) == 2 * 2 * 2 and len(data["sweeps"][0]["table"]) == 2 * 2 * 2
    assert (tmp_path / "rec.csv").read_text().startswith("sweep,level,policy,")
    text = readme.read_text()
    assert "![mean RMS against v_max](../out/sweep_v_max.png)" in text and "### Breaking points" in text


# ----------------------------------------------------------------------------- compensating specs
@pytest.mark.parametrize("comp, base", [("observer-comp", "observer"), ("fl-comp", "fl")])
def test_compensating_specs_without_a_gap_are_their_tuned_settings_uncompensated(comp, base):
    """With every gap option 0, compensate=True changes nothing: the spec is the nominal design with
    the settings of its own tuned file (``vfl tune --compensate``)."""
    from agents.policies import POLICY_SPECS
    from agents.policies.tuned import load_tuned
    from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy

    assert comp in POLICY_SPECS
    cls = ObserverLinearPolicy if base == "observer" else FeedbackLinearizationPolicy
    options = load_tuned(comp)
    bench = run({comp: comp, "nominal": lambda env: cls.from_env(env, **options)},
                **{**SMALL, "noise_levels": [1.0], "max_steps": 60})
    a, b = (bench.series[(p, "paper", "(1.5, 1)", 1.0)]["error"] for p in (comp, "nominal"))
    np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------------------------- the reality gap
@needs_gap
def test_gap_keywords_are_sweepable_with_the_envs_own_checks():
    known = sweepable_keywords()
    assert {"latency_steps", "latency_jitter", "actuator_tau", "accel_max", "slip_std",
            "calibration_error"} <= set(known)
    assert parse_sweep("actuator_tau=0,0.1:0.05,0.3").levels == (0, (0.1, 0.05), 0.3)
    check_sweeps([parse_sweep("actuator_tau=0,0.1:0.05,0.3"), parse_sweep("latency_steps=0,1,2,4")])
    for text, message in (("latency_steps=0,1.5", r"level '1.5': latency_steps must be an integer >= 0"),
                          ("latency_steps=0,-1", r"level '-1': latency_steps must be an integer >= 0"),
                          ("actuator_tau=0,0:0", r"levels '0' and '0:0' are the same value"),
                          ("actuator_tau=0.1:0.1:0.1", r"level '0.1:0.1:0.1': actuator_tau must be a pair"),
                          ("calibration_error=0,1", r"level '1': calibration_error must be")):
        with pytest.raises(ValueError, match=message):
            check_sweeps([parse_sweep(text)])


@needs_gap
def test_a_latency_sweep_keeps_common_random_numbers_and_compensation_helps():
    result = run_sweeps(["observer-tuned", "observer-comp"], sweeps=["latency_steps=0,3"],
                        **{**SMALL, "noise_levels": [1.0], "max_steps": 200, "seeds": [0, 1]})
    nominal = run(["observer-tuned", "observer-comp"], **{**SMALL, "noise_levels": [1.0], "max_steps": 200,
                                                          "seeds": [0, 1]})
    assert [r for r in result.records if r["level"] == 0] == [
        {"sweep": "latency_steps", "level": 0, **r} for r in nominal.records]
    rms = {(r["policy"], r["label"]): r["rms"] for r in result.table("latency_steps")}
    assert rms[("observer-comp", "3")] < rms[("observer-tuned", "3")]


def test_a_figure_gives_each_policy_or_run_set_one_colour_and_a_sets_runs_their_own_lines():
    from agents.benchmark.sweep import line_looks

    policies = ["observer", "sb3:runs/a", "sb3:runs/b", "dr/dr-seed0", "dr/dr-seed1", "dr/dr-seed2"]
    look = line_looks(policies, {"dr/dr-seed0": "dr", "dr/dr-seed1": "dr", "dr/dr-seed2": "dr"})
    colours = [look[p][0] for p in policies]
    assert len(set(colours[:4])) == 4, "policies not of one set never share a colour (a '/' in a spec too)"
    assert colours[3] == colours[4] == colours[5]
    assert len({look[p][1:] for p in policies[3:]}) == 3, "a set's runs differ by line style and marker"
    assert len(set(line_looks([f"p{i}" for i in range(13)]).values())) == 13
