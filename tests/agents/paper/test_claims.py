"""The claims of ``agents.paper.claims`` (small versions): records computed right, known cases, the CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from agents.paper.claims import (
    CONTROLLERS,
    Group,
    Mixture,
    attraction,
    lfs,
    sensitivity,
    simulate,
    slot_error,
    string_stability,
)
from agents.policies import make_policy
from vfl_env.envs.vector import FollowTheLeaderVectorEnv
from vfl_env.sim.config import make_config
from vfl_env.sim.maneuvers import Circle, Maneuver, Paper, RandomManeuver, StopAndGo, Straight

SLOT = (1.5, 1.0)
ON_SLOT = (1.5, 1.0, 0.0)


# ------------------------------------------------------------------------------------ rollout
@pytest.mark.parametrize("spec", ["observer", "fl-full"])
def test_simulate_equals_the_vector_env(spec):
    """Same seeds and start: the batched runner reproduces the vector env step for step (noise on)."""
    kw = dict(maneuver="random", dt=0.05, noise_std=1.0, desired=SLOT, sensing="pose",
              leader_velocity="known", max_steps=100)
    env = FollowTheLeaderVectorEnv(num_envs=3, **kw)
    policy = make_policy(spec, env)
    start = (2.0, 0.5, 0.2)
    obs, info = env.reset(seed=7, options={"relative_state": start})
    errors, state = [info["formation_error"]], None
    for _ in range(40):
        action, state = policy.predict(obs, state)
        obs, _, _, _, info = env.step(action)
        errors.append(info["formation_error"])
    run = simulate(spec, [Group(make_config(**kw), np.tile(start, (3, 1)), [7, 8, 9])], 40)[0]
    np.testing.assert_array_equal(run.error[:, :, 0], np.array(errors))
    assert run.survived.all() and run.t[-1] == pytest.approx(2.0)


def test_mixture_gives_each_env_its_maneuver():
    a, b = Paper(turn_rate=0.1, turn_start=0.0, turn_end=1.0), Circle(turn_rate=-0.5)
    mix = Mixture([a, b])
    params = np.stack([mix.params(0), mix.params(1), mix.params(0)])
    t = np.array([0.5, 0.5, 2.0])
    v, w = mix.velocity(t, params)
    np.testing.assert_allclose(v, 1.0)
    np.testing.assert_allclose(w, [0.1, -0.5, 0.0])
    assert mix.nominal_speed == 1.0
    with pytest.raises(ValueError, match="nominal speed"):
        Mixture([Straight(speed=1.0), Straight(speed=2.0)])


class _InPython(Maneuver):
    """``maneuver`` evaluated by its numpy ``velocity`` (a Mixture's rows are; the step kernel's own
    ``random`` differs from numpy's in the last bits)."""

    def __init__(self, maneuver):
        self.maneuver = maneuver

    @property
    def n_params(self) -> int:  # type: ignore[override]
        return self.maneuver.n_params

    @property
    def nominal_speed(self) -> float:
        return self.maneuver.nominal_speed

    def velocity(self, t, params):
        return self.maneuver.velocity(t, params)


@pytest.mark.parametrize("spec", ["observer", "fl-none"])
def test_a_mixture_group_in_one_env_equals_one_env_per_row(spec):
    """Per-row maneuver parameters in one env (reset option ``params``) give, bit for bit, what each
    row gives in an env of its own driving its maneuver (the kernel's when it has no parameters,
    else in Python with the row's parameters as its reset option), noise on."""
    from agents.common.rollout import Group as EnvGroup
    from agents.common.rollout import rollout
    from agents.paper.claims.rollout import _keywords

    members = [Paper(turn_rate=0.3, turn_start=0.5, turn_end=1.5), Circle(turn_rate=-0.2),
               StopAndGo(speed=1.0, min_speed=0.2, period=2.0), RandomManeuver(max_frequency=0.3)]
    mix = Mixture(members)
    rows = [0, 1, 2, 3, 3, 1]
    params = np.stack([mix.params(k, np.random.default_rng(i)) for i, k in enumerate(rows)])
    config = make_config(maneuver=mix, desired=SLOT, dt=0.05, noise_std=1.0, max_steps=60)
    start = np.tile([1.7, 0.8, 0.1], (len(rows), 1))
    seeds = [5, 6, 7, 8, 9, 10]
    run = simulate(spec, [Group(config, start, seeds, params)], 60)[0]
    policy = make_policy(spec, config)
    own = [m if not m.n_params else _InPython(m) for m in members]
    singles = [EnvGroup({**_keywords(config, 60), "maneuver": own[k]}, [seeds[i]],
                        {"relative_state": start[i], "params": params[i, 1:1 + own[k].n_params]})
               for i, k in enumerate(rows)]
    eps = rollout(policy, singles, record=("formation_error", "relative_state", "leader_velocity"))
    for i, ep in enumerate(eps):
        np.testing.assert_array_equal(run.error[:, i], ep["formation_error"][0])
        np.testing.assert_array_equal(run.relative_state[:, i], ep["relative_state"][0])
        np.testing.assert_array_equal(run.parent_velocity[:, i], ep["leader_velocity"][0, 1:])
        assert run.end_step[i, 0] == ep.steps[0, 0]
    assert len({tuple(run.parent_velocity[-1, i, 0]) for i in range(len(rows))}) == 5  # 5 paths


def test_slot_error_known_values():
    slot = np.array(SLOT)
    # at x3 = 0 it is the image error; rotating p by x3 about the camera keeps the slot error at 0
    assert slot_error(np.array([2.0, 1.0, 0.0]), slot) == pytest.approx(0.5)
    x3 = 0.4
    c, s = math.cos(x3), math.sin(x3)
    p = np.array([c * slot[0] - s * slot[1], s * slot[0] + c * slot[1]])
    assert slot_error(np.array([*p, x3]), slot) == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(p - slot) == pytest.approx(2 * np.linalg.norm(slot) * math.sin(x3 / 2))


# ------------------------------------------------------------------------- string stability
def _synthetic_run(peaks: list[float], settings) -> dict:
    """A chain run whose follower i has a triangular error pulse of height ``peaks[i]`` in the turn."""
    t = np.arange(0.0, settings.seconds + 1e-9, settings.dt)
    n = len(peaks)
    pulse = np.clip(1 - np.abs(t - 0.5 * sum(settings.turn)) / 2.0, 0, None)
    error = np.outer(pulse, peaks)
    rel = np.zeros((t.size, n, 3))
    rel[..., 0] = SLOT[0] + error  # the error along x1 only, x3 = 0: slot error = image error
    rel[..., 1] = SLOT[1]
    applied = np.ones((t.size, n, 2))
    return {"t": t, "error": error, "relative_state": rel, "applied": applied, "w_max": 2.0,
            "slot": np.array(SLOT), "zeta": 1.0, "end_reason": np.array(["truncated"] * n)}


def test_amplification_is_the_ratio_of_peaks():
    s = string_stability.StringSettings.quick()
    recs = string_stability.chain_records("x", "echelon", SLOT, _synthetic_run([0.2, 0.4, 0.1], s), s)
    assert [r["peak"] for r in recs] == pytest.approx([0.2, 0.4, 0.1])
    assert math.isnan(recs[0]["amp_peak"])
    assert [r["amp_peak"] for r in recs[1:]] == pytest.approx([2.0, 0.25])
    assert [r["amp_peak_slot"] for r in recs[1:]] == pytest.approx([2.0, 0.25])
    (row,) = string_stability.string_summary(recs)
    assert row["max_amp_peak"] == pytest.approx(2.0) and row["last_over_first_peak"] == pytest.approx(0.5)
    assert not row["string_stable"]
    recs = string_stability.chain_records("x", "column", SLOT, _synthetic_run([0.3, 0.3, 0.2], s), s)
    assert string_stability.string_summary(recs)[0]["string_stable"]  # equal peaks: not amplified


def test_chain_records_of_a_real_run():
    s = dataclasses.replace(string_stability.StringSettings.quick(), controllers=("observer",),
                            geometries=(("column", (1.5, 0.0)),))
    runs: dict = {}
    recs = string_stability.string_records(s, runs=runs)
    run = runs[("observer", "column")]
    assert len(recs) == s.n_followers and run["error"].shape == (s.steps + 1, s.n_followers)
    assert run["error"][0] == pytest.approx(0.0, abs=1e-12)  # started exactly on the slots
    after = run["t"] >= s.settle
    for i, r in enumerate(recs):
        assert r["peak"] == pytest.approx(np.max(run["error"][after, i]))
        if i:
            assert r["amp_peak"] == pytest.approx(r["peak"] / recs[i - 1]["peak"])


def test_without_actuator_limits_fl_full_multiplies_the_turn_rate_down_the_chain():
    s = dataclasses.replace(string_stability.StringSettings.quick(), geometries=(("echelon", (1.5, 1.0)),))
    wide = string_stability.wide_records(s)
    assert [r["limits"] for r in wide] == [list(s.wide_limits)] * s.n_followers
    assert wide[0]["max_abs_w"] > 2.0  # follower 1 already exceeds the env's w_max
    growth = string_stability.turn_rate_growth(wide, s.wide_limits[1])
    assert growth[0][0] > 3.0  # the first link multiplies the peak turn rate
    lines = string_stability.wide_findings(s, wide)
    assert len(lines) == 1 and "capped by w_max = 2 rad/s" in lines[0]


# ---------------------------------------------------------------------------------------- LFS
def test_lfs_full_feedforward_is_exact_when_the_leader_only_changes_speed():
    s = dataclasses.replace(lfs.LFSSettings.quick(), controllers=("fl-full", "fl-none"), turn_rates=(0.3,))
    recs = lfs.lfs_records(s)
    stop = [r for r in recs if r["family"] == "stop_and_go"]
    assert all(r["bound"] < 1e-6 for r in stop if r["controller"] == "fl-full")
    assert all(r["bound"] > 0.1 for r in stop if r["controller"] == "fl-none")
    turn = next(r for r in recs if r["family"] == "paper")
    assert turn["peak_dw_l"] == pytest.approx(0.3 / s.dt)  # a step in w_l shows as |jump| / dt
    assert turn["peak_w_l"] == pytest.approx(0.3) and turn["peak_v_l"] == pytest.approx(1.0)
    circle = next(r for r in recs if r["family"] == "circle" and r["controller"] == "fl-full")
    assert circle["peak_a2"] == pytest.approx(0.3)  # eq. 26: a steady turn is a constant a2 = w_l


# --------------------------------------------------------------------------------- attraction
def test_random_starts_cover_the_open_annulus():
    x = attraction.random_starts(500, 0.5, 4.0, seed=1)
    r = np.hypot(x[:, 0], x[:, 1])
    assert x.shape == (500, 3) and np.all((r > 0.5) & (r < 4.0))
    assert np.all((x[:, 2] >= -np.pi) & (x[:, 2] < np.pi)) and np.abs(x[:, 2]).max() > 3.0
    np.testing.assert_array_equal(x, attraction.random_starts(500, 0.5, 4.0, seed=1))


def test_attraction_start_on_slot_succeeds_and_criterion_is_applied():
    s = dataclasses.replace(attraction.AttractionSettings.quick(), seconds=6.0)
    # on the slot; at r = 3.99 with the leader moving out of range (lost in the first step whatever
    # the follower does); the Sec. V start
    starts = np.array([ON_SLOT, (-0.64, -3.94, -1.30), (2.0, 0.5, 0.2)])
    recs = attraction.attraction_records(s, starts=starts)
    assert len(recs) == len(CONTROLLERS) * len(starts)
    for r in recs:
        assert r["success"] == (r["outcome"] == "success")
        if r["outcome"] == "success":
            assert r["final"] < s.threshold
        elif r["outcome"] == "not_converged":
            assert r["final"] >= s.threshold and r["end_time"] == pytest.approx(s.seconds)
        else:
            assert r["end_time"] < s.seconds
    on_slot = {r["controller"]: r for r in recs if r["start"] == 0}
    for spec in ("fl-full", "fl-speed", "observer"):
        assert on_slot[spec]["success"] and on_slot[spec]["reached_ref"]
    # fl-none settles at its offset equilibrium: not at the slot, but where it goes from the slot
    assert on_slot["fl-none"]["outcome"] == "not_converged" and on_slot["fl-none"]["reached_ref"]
    edge = [r for r in recs if r["start"] == 1]
    assert all(r["outcome"] == "lost_sight" and r["end_time"] == pytest.approx(s.dt) for r in edge)
    summary = attraction.attraction_summary(recs)
    assert {r["controller"] for r in summary} == set(CONTROLLERS)
    assert all(r["success"] + r["not_converged"] + r["collision"] + r["lost_sight"] == 3 for r in summary)


# -------------------------------------------------------------------------------- sensitivity
def test_noise_zero_is_deterministic_and_noise_is_per_seed():
    s = dataclasses.replace(sensitivity.SensitivitySettings.quick(), controllers=("fl-speed",),
                            noise_levels=(0.0, 2.0), dts=(0.05,), dt_noise=(0.0,), seeds=2)
    recs = sensitivity.sensitivity_records(s)
    again = sensitivity.sensitivity_records(s)
    assert recs == again
    clean = [r for r in recs if r["noise_std"] == 0.0]
    noisy = [r for r in recs if r["noise_std"] == 2.0]
    assert clean[0]["rms"] == clean[1]["rms"] and clean[0]["peak_turn"] == clean[1]["peak_turn"]
    assert noisy[0]["rms"] != noisy[1]["rms"] and min(r["rms"] for r in noisy) > clean[0]["rms"]
    rows = sensitivity.sensitivity_summary(recs)
    row = next(r for r in rows if r["noise_std"] == 2.0)
    assert row["rms_mean"] == pytest.approx(np.mean([r["rms"] for r in noisy]))


# ------------------------------------------------------------------------------------------ CLI
def test_cli_quick_writes_every_page_figure_and_json(tmp_path, capsys):
    from agents.cli import main

    out, js = tmp_path / "out", tmp_path / "r.json"
    assert main(["reproduce", "--quick", "--out", str(out), "--json", str(js), "--no-progress"]) == 0
    readme = (out / "README.md").read_text()
    assert "Quick mode" in readme and "## The paper's claims, measured" in readme
    assert "| Controller 2, observer + linear | `observer` |" in readme
    for name in ("README.md", "string_stability.md", "lfs.md", "attraction.md", "sensitivity.md"):
        assert (out / "claims" / name).stat().st_size > 500
        assert f"(claims/{name})" in readme or name == "README.md"
    for name in ("string_stability.png", "string_stability_series.png", "lfs.png", "attraction.png",
                 "sensitivity.png"):
        data = (out / "claims" / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 400_000
        assert f"]({name})" in (out / "claims" / "README.md").read_text() + "".join(
            (out / "claims" / p).read_text() for p in ("string_stability.md", "lfs.md", "attraction.md",
                                                        "sensitivity.md"))
    payload = json.loads(js.read_text())
    assert set(payload["claims"]) == {"string", "lfs", "attraction", "sensitivity"}
    assert payload["quick"] is True and set(payload["runs"]) == set(CONTROLLERS)
    for claim in payload["claims"].values():
        assert claim["verdict"]["holds"] in ("yes", "no", "partly", "n/a") and claim["summary"]
    assert "claim attraction: holds here?" in capsys.readouterr().out


def test_cli_only_runs_the_chosen_part(tmp_path):
    from agents.cli import main

    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--only", "lfs", "--no-plots", "--out", str(out),
                 "--no-progress"]) == 0
    assert (out / "claims" / "lfs.md").exists() and not (out / "README.md").exists()
    assert not (out / "claims" / "string_stability.md").exists() and not list(out.rglob("*.png"))
    assert not (out / "claims" / "README.md").exists()  # the index needs every claim
