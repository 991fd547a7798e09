"""The evaluation harness: common random numbers, metrics, outputs, the CLI."""

import json

import gymnasium as gym
import numpy as np
import pytest

import vfl_env  # noqa: F401
from agents.cli import main as cli_main
from agents.evaluate import run
from agents.policies import make_policy

ENV_ID = "vfl_env/FollowTheLeader-v0"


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
    bench = run([spec], ["weave"], seeds=[3, 4], noise_levels=[1.0], max_steps=60, progress=False)
    config = {"leader_velocity": "known"} if spec == "fl-full" else {}
    for j, seed in enumerate([3, 4]):
        expected = _gym_loop(spec, seed, 60, maneuver="weave", noise_std=1.0, **config)
        got = bench.series[(spec, "weave", 1.0)]["error"][j, :, 0]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        assert bench.records[j]["rms"] == pytest.approx(np.sqrt(np.mean(expected**2)))


def test_common_random_numbers_every_policy_meets_the_same_leader_and_start():
    bench = run(["observer", "fl-none", "random"], ["stop_and_go"], seeds=[0, 1], noise_levels=[0.0],
                max_steps=40, progress=False)
    series = [bench.series[(p, "stop_and_go", 0.0)] for p in ("observer", "fl-none", "random")]
    for s in series[1:]:
        np.testing.assert_array_equal(s["leader_xy"][:, :5], series[0]["leader_xy"][:, :5])
        np.testing.assert_array_equal(s["error"][:, 0], series[0]["error"][:, 0])  # same start
        np.testing.assert_array_equal(s["follower_xy"][:, 0], series[0]["follower_xy"][:, 0])
    assert not np.array_equal(series[0]["error"][0, 0], series[0]["error"][1, 0])  # seeds differ


def wiggle(t):
    return 0.8, 0.3 * np.sin(t)


def test_user_callable_maneuvers_and_early_ends():
    bench = run(["fl-speed", ("reverse", lambda env: _Reverse())], [("wiggle", wiggle)], seeds=[0],
                noise_levels=[0.0], max_steps=200, progress=False, r_max=2.2)
    rows = {r["policy"]: r for r in bench.summary()}
    assert rows["fl-speed"]["success"] == 1.0 and rows["fl-speed"]["lost_sight"] == 0.0
    assert rows["reverse"]["lost_sight"] == 1.0 and rows["reverse"]["success"] == 0.0
    assert rows["reverse"]["settling_time"] == float("inf")
    rec = next(r for r in bench.records if r["policy"] == "reverse")
    assert rec["steps"] < 200 and rec["end_reason"] == "lost_sight"


class _Reverse:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(np.array([-1.0, 0.0], dtype=np.float32), (len(obs), 1)), state


def test_chain_reports_per_follower_peaks_and_amplification():
    bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], n_followers=3, max_steps=30,
                progress=False)
    row = bench.summary()[0]
    assert {"peak_f0", "peak_f1", "peak_f2", "amplification"} <= set(row)
    assert row["amplification"] == pytest.approx(row["peak_f2"] / row["peak_f0"])
    # started exactly at the slots behind a straight leader: no error, so no amplification ratio
    bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], n_followers=3, start="slot",
                max_steps=30, progress=False)
    assert all(r["peak"] < 1e-3 for r in bench.records)
    assert np.isnan(bench.summary()[0]["amplification"])


def test_cli_writes_table_csv_json_and_plots(tmp_path, capsys, monkeypatch, tiny_run):
    save, _ = tiny_run
    (tmp_path / "my_maneuvers.py").write_text("import math\n\n\ndef wiggle(t):\n"
                                             "    return 0.8, 0.3 * math.sin(t)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code = cli_main(["evaluate", "--policies", f"sb3:{save}", "observer", "--maneuvers", "paper",
                     "my_maneuvers:wiggle", "--seeds", "2", "--noise", "0", "1",
                     "--max-steps", "40", "--csv", str(tmp_path / "r.csv"), "--json",
                     str(tmp_path / "r.json"), "--out", str(tmp_path / "png"), "--no-progress-bar"])
    assert code == 0
    out = capsys.readouterr().out
    assert "| policy |" in out and "wiggle" in out and "observer" in out
    data = json.loads((tmp_path / "r.json").read_text())
    assert len(data["records"]) == 2 * 2 * 2 * 2
    assert (tmp_path / "r.csv").read_text().startswith("policy,maneuver,noise_std,seed,follower,rms")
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
