"""The evaluation harness: common random numbers, metrics, outputs, the CLI."""

import json

import gymnasium as gym
import numpy as np
import pytest

import vfl_env  # noqa: F401
from agents.benchmark.harness import end_reason_name, run
from agents.benchmark.results import Benchmark
from agents.cli import main as cli_main
from agents.common.text import plural
from agents.policies import make_policy

ENV_ID = "vfl_env/FollowTheLeader-v1"


def _gym_loop(spec, seed, steps, **config):
    env = gym.make(ENV_ID, max_steps=steps, **config)
    policy = make_policy(spec, env)
    obs, info = env.reset(seed=seed)
    errors, state, start = [info["formation_error"]], None, True
    while True:
        action, state = policy.predict(obs, state, np.array([start]))
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        errors.append(info["formation_error"])
        if terminated or truncated:
            return np.array(errors)


@pytest.mark.parametrize("spec", ["observer", "fl-full"])
def test_harness_equals_one_gym_make_env_per_seed(spec):
    bench = run([spec], ["weave"], seeds=[3, 4], noise_levels=[1.0], slots=[(1.5, 1.0)], max_steps=60,
                progress=False)
    config = {"leader_velocity": "known"} if spec == "fl-full" else {}
    for j, seed in enumerate([3, 4]):
        expected = _gym_loop(spec, seed, 60, maneuver="weave", noise_std=1.0, **config)
        got = bench.series[(spec, "weave", "(1.5, 1)", 1.0)]["error"][j, :, 0]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        assert bench.records[j]["rms"] == pytest.approx(np.sqrt(np.mean(expected**2)))


def test_common_random_numbers_every_policy_meets_the_same_leader_and_start():
    bench = run(["observer", "fl-none", "random"], ["stop_and_go"], seeds=[0, 1], noise_levels=[0.0],
                slots=[(1.0, -1.0)], max_steps=40, progress=False)
    series = [bench.series[(p, "stop_and_go", "(1, -1)", 0.0)] for p in ("observer", "fl-none", "random")]
    for s in series[1:]:
        np.testing.assert_array_equal(s["leader_xy"][:, :5], series[0]["leader_xy"][:, :5])
        np.testing.assert_array_equal(s["error"][:, 0], series[0]["error"][:, 0])  # same start
        np.testing.assert_array_equal(s["follower_xy"][:, 0], series[0]["follower_xy"][:, 0])
    assert not np.array_equal(series[0]["error"][0, 0], series[0]["error"][1, 0])  # seeds differ


def wiggle(t):
    return 0.8, 0.3 * np.sin(t)


def test_user_callable_maneuvers_and_early_ends():
    bench = run(["fl-speed", ("reverse", lambda env: _Reverse())], [("wiggle", wiggle)], seeds=[0],
                noise_levels=[0.0], slots=[(1.5, 1.0)], max_steps=200, progress=False, r_max=2.2)
    rows = {r["policy"]: r for r in bench.summary()}
    assert rows["fl-speed"]["success"] == 1.0 and rows["fl-speed"]["lost_sight"] == 0.0
    assert rows["reverse"]["lost_sight"] == 1.0 and rows["reverse"]["success"] == 0.0
    assert rows["reverse"]["settling_time"] == float("inf")
    rec = next(r for r in bench.records if r["policy"] == "reverse")
    assert rec["steps"] < 200 and rec["end_reason"] == "lost_sight"


class _Reverse:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(np.array([-1.0, 0.0], dtype=np.float32), (len(obs), 1)), state


def test_chain_reports_per_follower_late_peaks_and_per_link_amplification():
    bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)], n_followers=3,
                max_steps=200, late=2.0, progress=False)
    row = bench.summary()[0]
    assert {"peak_f0", "peak_f1", "peak_f2", "amp_f1", "amp_f2", "amplification"} <= set(row)
    peaks = [max(r["peak_late"] for r in bench.records if r["follower"] == i) for i in range(3)]
    assert [row[f"peak_f{i}"] for i in range(3)] == pytest.approx(peaks)
    assert row["amp_f1"] == pytest.approx(peaks[1] / peaks[0])
    assert row["amp_f2"] == pytest.approx(peaks[2] / peaks[1])
    assert row["amplification"] == pytest.approx(peaks[2] / peaks[0])
    assert "Chain of 3" in bench.markdown()
    # started exactly at the slots behind a straight leader: no error, so no amplification ratio
    bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)], n_followers=3,
                start="slot", max_steps=30, late=0.0, progress=False)
    assert all(r["peak"] < 1e-3 for r in bench.records)
    assert np.isnan(bench.summary()[0]["amplification"])


def test_amplification_follows_the_formation_links_not_the_follower_order():
    """A wedge's followers all follow the leader: no link, so no amplification and no "Chain" heading;
    a parent list gets a ratio per follower-to-follower link, over that follower's own parent."""
    bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)], n_followers=3,
                formation="wedge", max_steps=120, late=1.0, progress=False)
    row = bench.summary()[0]
    assert {"peak_f0", "peak_f1", "peak_f2"} <= set(row)
    assert not any(k.startswith("amp") for k in row) and "amplification" not in row
    text = bench.markdown()
    assert "Wedge of 3" in text and "Chain of" not in text and "amp_f" not in text
    bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)], n_followers=3,
                formation=[-1, 0, 0], max_steps=120, late=1.0, progress=False)
    row = bench.summary()[0]
    assert row["amp_f1"] == pytest.approx(row["peak_f1"] / row["peak_f0"])
    assert row["amp_f2"] == pytest.approx(row["peak_f2"] / row["peak_f0"])  # its parent, not follower 1
    assert "amplification" not in row
    assert "Formation of 3 (parents [-1, 0, 0]" in bench.markdown()


def test_a_wedge_scenario_is_a_v_scaled_to_its_slot_not_every_follower_on_one_spot():
    from agents.benchmark.harness import scenario_slots
    from vfl_env.sim.formation import default_slots

    assert scenario_slots({}, (1.5, 1.0)) == (1.5, 1.0)
    assert scenario_slots({"n_followers": 5, "formation": "chain"}, (1.5, 1.0)) == (1.5, 1.0)
    v = scenario_slots({"n_followers": 3, "formation": "wedge"}, (1.0, -1.0))
    np.testing.assert_allclose(v, default_slots((-1, -1, -1), base=(1.0, -1.0), r_min=0.5, r_max=4.0))
    assert v[0] == (1.0, -1.0) and v[1] == (1.0, 1.0) and len(set(v)) == 3
    # a narrower r_max shrinks the V to fit, as the env's own default slots do
    small = scenario_slots({"n_followers": 3, "formation": "wedge", "r_max": 2.5}, (1.0, -1.0))
    assert max(np.hypot(*row) for row in small) < 2.5


def test_a_wedge_too_large_to_spread_is_refused_with_advice_a_scenario_can_take():
    from agents.benchmark.harness import scenario_slots

    with pytest.raises(ValueError, match="fit at most 14 followers") as err:
        scenario_slots({"n_followers": 15, "formation": "wedge"}, (1.5, 1.0))
    message = str(err.value)
    assert "desired=" not in message  # the env keyword no scenario (nor vfl evaluate) can pass
    assert "formation='wedge'" in message and "formation 'chain'" in message


def test_slots_are_separate_scenarios_with_both_errors():
    slots = [(1.5, 1.0), (1.0, -1.0)]
    bench = run(["fl-speed", "observer"], ["paper"], seeds=[0], noise_levels=[0.0], slots=slots,
                max_steps=60, progress=False)
    assert bench.slots == ["(1.5, 1)", "(1, -1)"]
    assert {(r["policy"], r["slot"]) for r in bench.summary()} == {
        (p, s) for p in ("fl-speed", "observer") for s in bench.slots}
    # the desired slot really changes: the observation carries it, the start is drawn around it
    for label, slot in zip(bench.slots, slots):
        s = bench.series[("observer", "paper", label, 0.0)]
        np.testing.assert_allclose(s["slots"][0], slot)
        assert np.linalg.norm(s["image_xy"][0, 0, 0] - slot) < 0.6
    for r in bench.records:
        assert np.isfinite(r["rms_sep"]) and np.isfinite(r["rms_bearing"]) and r["rms_sep"] <= r["rms"] + 1e-9
    with pytest.raises(ValueError, match="not both"):
        run(["observer"], ["paper"], seeds=[0], slots=slots, desired=(1.5, 1.0), progress=False)
    one = run(["observer"], ["paper"], seeds=[0], noise_levels=[0.0], desired=(1.0, -1.0), max_steps=20,
              progress=False)
    assert one.slots == ["(1, -1)"] and one.rms_table()[0]["mean"] == one.records[0]["rms"]


def test_separation_and_bearing_error_from_the_exact_relative_state():
    from agents.benchmark.metrics import separation_bearing_errors

    # the slot itself, rotated by x3: image error but on controller 1's target (r*, psi*)
    slot = np.array([1.5, 1.0])
    x3 = 0.3
    c, s = np.cos(x3), np.sin(x3)
    rel = np.array([[c * 1.5 - s * 1.0, s * 1.5 + c * 1.0, x3], [1.5, 1.0, 0.0], [3.0, 2.0, 0.0]])
    sep, bearing = separation_bearing_errors(rel, slot)
    np.testing.assert_allclose(sep, [0.0, 0.0, np.hypot(1.5, 1.0)], atol=1e-12)
    np.testing.assert_allclose(bearing, [0.0, 0.0, 0.0], atol=1e-12)
    _, bearing = separation_bearing_errors(np.array([[-1.0, -1e-9, 0.0]]), np.array([-1.0, 1e-9]))
    assert abs(bearing[0]) < 1e-6  # wrapped, not 2 pi


def _fake(policy, seed, rms, noise=0.0, slot="(1.5, 1)", maneuver="paper"):
    rec = {"policy": policy, "maneuver": maneuver, "slot": slot, "noise_std": noise, "seed": seed,
           "follower": 0, "steps": 10, "end_reason": "time_limit"}
    rec.update({m: rms for m in ("rms", "rms_sep", "rms_bearing", "peak", "peak_late", "final",
                                 "settling_time", "effort", "action_rate")})
    rec.update(collision=False, lost_sight=False, success=True)
    return rec


def test_ranking_orders_by_mean_rms_with_t_intervals_over_seeds():
    bench = Benchmark(settings={"seeds": [0, 1, 2]})
    for seed, a in enumerate([0.1, 0.2, 0.3]):  # per seed, two scenarios
        bench.records += [_fake("A", seed, a), _fake("A", seed, a + 0.1, maneuver="weave"),
                          _fake("B", seed, 0.05), _fake("B", seed, 0.07, maneuver="weave")]
    ranking = bench.ranking()
    assert [r["policy"] for r in ranking] == ["B", "A"] and [r["rank"] for r in ranking] == [1, 2]
    a = ranking[1]
    per_seed = np.array([0.15, 0.25, 0.35])
    half = 4.302652729911275 * per_seed.std(ddof=1) / np.sqrt(3)  # t(0.975, 2)
    assert a["rms"] == pytest.approx(0.25)
    assert (a["rms_lo"], a["rms_hi"]) == pytest.approx((0.25 - half, 0.25 + half))
    assert a["worst_rms"] == pytest.approx(0.3) and a["lost"] == 0
    one = Benchmark(settings={"seeds": [0]}, records=[_fake("A", 0, 0.1)])
    row = one.ranking()[0]
    assert np.isnan(row["rms_lo"]) and "1 seed;" in one.markdown() and "1 seeds" not in one.markdown()
    assert plural(1, "seed") == "1 seed" and plural(2, "slot") == "2 slots"


def test_comparison_against_the_best_baseline_per_scenario():
    bench = Benchmark(settings={"seeds": [0, 1]})
    for seed in (0, 1):
        bench.records += [_fake("L", seed, 0.02), _fake("L", seed, 0.06, maneuver="weave"),
                          _fake("X", seed, 0.03), _fake("X", seed, 0.04, maneuver="weave"),
                          _fake("Y", seed, 0.01), _fake("Y", seed, 0.09, maneuver="weave")]
    row = bench.comparison("L", ["X", "Y"])[0]
    assert row["best_baseline"] == "X" and row["best_rms"] == pytest.approx(0.035)
    assert row["rms"] == pytest.approx(0.04)
    assert row["max_ratio"] == pytest.approx(2.0)  # paper: 0.02 vs Y's 0.01
    assert row["mean_ratio"] == pytest.approx((2.0 + 1.5) / 2)  # weave: 0.06 vs X's 0.04
    assert row["worse_in"] == ["paper @ (1.5, 1) (2.00x)", "weave @ (1.5, 1) (1.50x)"]
    assert "L against the best of X, Y" in bench.markdown(compare="L", against=["X", "Y"])
    with pytest.raises(ValueError, match="missing"):
        bench.comparison("L", ["Z"])


def test_json_writes_inf_and_nan_as_null(tmp_path):
    rec = _fake("A", 0, 0.1)
    rec.update(settling_time=float("inf"), final=float("nan"))
    bench = Benchmark(settings={"seeds": [0]}, records=[rec])
    bench.write_json(tmp_path / "r.json")
    data = json.loads((tmp_path / "r.json").read_text())  # strict: no Infinity/NaN tokens
    assert data["records"][0]["settling_time"] is None and data["records"][0]["final"] is None
    assert data["ranking"][0]["rms_lo"] is None


def test_end_reason_names_accept_strings_and_int_codes():
    import enum

    class EndReason(enum.IntEnum):
        NONE = 0
        COLLISION = 1
        LOST_SIGHT = 2
        PARENT_LOST = 3
        TIME_LIMIT = 4

    assert [end_reason_name(c) for c in EndReason] == ["", "collision", "lost_sight", "parent_lost", ""]
    assert [end_reason_name(s) for s in ("", "collision", "lost_sight", "parent_lost")] == [
        "", "collision", "lost_sight", "parent_lost"]
    assert end_reason_name(np.int8(2)) == "lost_sight"
    with pytest.raises(ValueError, match="end_reason"):
        end_reason_name(9)


def test_readme_sections_are_replaced_between_markers(tmp_path):
    from agents.cli import main as vfl
    from agents.tools.readme import replace_section

    path = tmp_path / "README.md"
    path.write_text("# t\n<!-- begin: bench -->\nold\n<!-- end: bench -->\ntail\n")
    (tmp_path / "body.md").write_text("| a |\n")
    assert vfl(["readme", str(path), "bench", "--from", str(tmp_path / "body.md")]) == 0
    assert path.read_text() == "# t\n<!-- begin: bench -->\n| a |\n<!-- end: bench -->\ntail\n"
    with pytest.raises(ValueError, match="exactly one"):
        replace_section("no markers", "bench", "x")
    with pytest.raises(ValueError, match="section name"):
        replace_section("", "bad name", "x")
    # an empty body (the command piped in failed before printing) leaves the section as it was
    (tmp_path / "empty.md").write_text("\n")
    with pytest.raises(SystemExit, match="empty.*left as it was"):
        vfl(["readme", str(path), "bench", "--from", str(tmp_path / "empty.md")])
    assert "| a |" in path.read_text()


def test_cli_writes_table_csv_json_and_plots(tmp_path, capsys, monkeypatch, tiny_run):
    save, _ = tiny_run
    (tmp_path / "my_maneuvers.py").write_text("import math\n\n\ndef wiggle(t):\n"
                                             "    return 0.8, 0.3 * math.sin(t)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- begin: evaluate -->\n<!-- end: evaluate -->\nend\n")
    code = cli_main(["evaluate", "--policies", f"sb3:{save}", "observer", "--maneuvers", "paper",
                     "my_maneuvers:wiggle", "--slots", "1.5,1", "1,-1", "--seeds", "2", "--noise", "0", "1",
                     "--max-steps", "40", "--csv", str(tmp_path / "r.csv"), "--json",
                     str(tmp_path / "r.json"), "--out", str(tmp_path / "png"), "--readme", str(readme),
                     "--no-progress-bar"])
    assert code == 0
    out = capsys.readouterr().out
    assert "| policy |" in out and "wiggle" in out and "observer" in out and "95 % CI" in out
    data = json.loads((tmp_path / "r.json").read_text())
    assert len(data["records"]) == 2 * 2 * 2 * 2 * 2  # policies x maneuvers x slots x noise x seeds
    assert {r["slot"] for r in data["records"]} == {"(1.5, 1)", "(1, -1)"}
    assert (tmp_path / "r.csv").read_text().startswith("policy,maneuver,slot,noise_std,seed,follower,rms")
    text = readme.read_text()
    assert text.startswith("intro\n<!-- begin: evaluate -->\nRanking")
    assert text.endswith("<!-- end: evaluate -->\nend\n")
    assert "All metrics" not in text
    pngs = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert pngs == ["error_noise0px.png", "error_noise1px.png", "trajectories_noise0px.png",
                    "trajectories_noise1px.png"]


def test_cli_help_and_bad_input(capsys):
    for cmd, flag in (("evaluate", "--policies"), ("train", "--total-timesteps")):
        with pytest.raises(SystemExit) as exit_:
            cli_main([cmd, "--help"])
        assert exit_.value.code == 0
        assert flag in capsys.readouterr().out
    with pytest.raises(SystemExit, match="maneuver"):
        cli_main(["evaluate", "--policies", "observer", "--maneuvers", "no_such", "--no-progress-bar"])
    with pytest.raises(SystemExit, match="policy must be one of"):
        cli_main(["evaluate", "--policies", "nope", "--maneuvers", "paper", "--max-steps", "5",
                  "--no-progress-bar"])


class _Ahead:
    """A hand-written policy object: full speed ahead, no turn; counts its calls."""

    def __init__(self):
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        return np.tile([0.5, 0.0], (len(observation), 1)), state


def test_python_api_takes_a_dict_of_specs_factories_and_policy_objects():
    def make(env):
        assert env.unwrapped.config.sensing == "pose"  # its env_keywords were honoured
        return lambda obs: np.zeros((len(obs), 2))  # a plain callable obs -> actions

    make.env_keywords = {"sensing": "pose"}
    ahead = _Ahead()
    bench = run({"still": make, "ahead": ahead, "fl": "fl-speed"}, ["paper"], seeds=[0, 1],
                noise_levels=[0.0], slots=[(1.5, 1.0)], max_steps=30, progress=False)
    assert bench.policies == ["still", "ahead", "fl"]
    assert ahead.calls == 1 + 30  # the protocol check's one step before the run, then the episode
    rows = bench.table("ranking")
    assert [r["rank"] for r in rows] == [1, 2, 3] and {r["policy"] for r in rows} == set(bench.policies)
    assert bench.table("records") == bench.records and len(bench.records) == 6
    with pytest.raises(ValueError, match="table must be one of"):
        bench.table("chain")
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match=r"needs pandas .* Benchmark.table\('summary'\)"):
            bench.to_pandas("summary")
    else:
        assert list(bench.to_pandas("summary")["policy"]) == bench.policies


def test_python_api_refuses_a_policy_that_breaks_the_protocol_before_the_run():
    class OneRow(_Ahead):
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            self.calls += 1
            return np.zeros(2), state

    bad = OneRow()
    with pytest.raises(ValueError, match=r"policy 'bad' returned actions of shape \(2,\) for observations of "
                                         r"shape \(3, 5\); expected \(3, 2\)"):
        run([("fl", "fl-speed"), ("bad", bad)], ["paper"], seeds=[0, 1, 2], noise_levels=[0.0],
            slots=[(1.5, 1.0)], max_steps=30, progress=False)
    assert bad.calls == 1
    with pytest.raises(ValueError, match="policy names must be distinct"):
        run([("a", "fl-speed"), "a=observer"], ["paper"], seeds=[0], progress=False)
    with pytest.raises(ValueError, match="maneuver names must be distinct"):
        run(["observer"], ["paper", "paper"], seeds=[0], progress=False)
    with pytest.raises(ValueError, match="a list of specs"):
        run("observer", ["paper"], seeds=[0], progress=False)


class _Bar:
    """Stands in for tqdm: records the total and every update."""

    made: list = []

    def __init__(self, total=None, **kwargs):
        self.total, self.updates = total, []
        _Bar.made.append(self)

    def update(self, n=1):
        self.updates.append(n)

    def set_postfix_str(self, *args, **kwargs):
        pass

    def close(self):
        pass


def test_progress_counts_episodes(monkeypatch):
    import tqdm.auto

    monkeypatch.setattr(tqdm.auto, "tqdm", _Bar)
    run(["observer"], ["paper"], seeds=[0, 1], noise_levels=[0.0, 1.0], slots=[(1.5, 1.0)], max_steps=20)
    bar = _Bar.made[-1]
    assert bar.total == 4 and sum(bar.updates) == 4 and bar.updates == [2, 2]  # 2 seeds end per job
    run(["observer"], ["paper"], seeds=[0, 1, 2], noise_levels=[0.0], slots=[(1.5, 1.0)], max_steps=20,
        n_followers=2)
    bar = _Bar.made[-1]
    # a formation: one episode per seed (its followers share it); the seeds run as rows of one batch
    # and all last the 20 steps, so they end together
    assert bar.total == 3 and bar.updates == [3]
