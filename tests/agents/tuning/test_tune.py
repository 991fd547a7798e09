"""vfl tune: reproducible from its seed, and blind to every held-out maneuver and slot."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import vfl_env
from agents.benchmark import distribution
from agents.cli import build_parser
from agents.cli import main as cli_main
from agents.policies import make_policy
from agents.tuning import tune
from vfl_env.sim.maneuvers import RandomManeuver

TINY = ["--budget", "600", "--population", "3", "--elite", "2", "--scenarios", "2", "--validation", "1",
        "--max-steps", "40", "--no-progress"]


@pytest.mark.parametrize("policy", ["observer", "fl"])
def test_same_seed_same_settings(policy, tmp_path):
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for path in paths:
        assert cli_main(["tune", "--policy", policy, "--seed", "3", "--out", str(path), *TINY]) == 0
    a, b = (json.loads(p.read_text()) for p in paths)
    a.pop("timing"), b.pop("timing")
    assert a == b
    assert a["generations"] >= 2 and a["env_steps"] <= 600
    assert a["command"].startswith(f"vfl tune --policy {policy} --seed 3 --budget 600")
    other = tune.main(tune.TuneArgs(policy=policy, seed=4, budget=600, population=3, elite=2, scenarios=2,
                                    validation=1, max_steps=40, out=None, progress=False))
    assert other["history"] != a["history"]  # a different seed searches differently


def test_search_never_builds_a_held_out_env(monkeypatch):
    built, checked = [], []
    real_env, real_check = vfl_env.FollowTheLeaderVectorEnv, distribution.check_training

    def recording_env(num_envs, **config):
        built.append(config)
        return real_env(num_envs=num_envs, **config)

    def recording_check(config):
        checked.append(config)
        return real_check(config)

    monkeypatch.setattr(vfl_env, "FollowTheLeaderVectorEnv", recording_env)
    monkeypatch.setattr(distribution, "check_training", recording_check)
    tune.main(tune.TuneArgs(policy="observer", seed=0, budget=500, population=2, elite=1, scenarios=2,
                            validation=2, max_steps=30, out=None, progress=False))
    assert len(built) >= 4 and len(checked) == len(built)
    for config in built:
        assert isinstance(config["maneuver"], RandomManeuver)
        assert not distribution.is_held_out_slot(config["desired"])
        held = np.asarray(distribution.HELD_OUT_SLOTS)
        assert np.min(np.linalg.norm(held - np.asarray(config["desired"]), axis=-1)) >= \
            distribution.EXCLUSION_RADIUS
        assert config["dt"] in distribution.TRAIN_DTS


def test_guard_refuses_a_held_out_scenario(monkeypatch):
    held = distribution.Scenario(maneuver=RandomManeuver(), desired=distribution.PAPER_SLOT, dt=0.05,
                                 noise_std=0.0, dropout=0.0)
    monkeypatch.setattr(distribution, "sample_scenarios", lambda n, seed=0, **draw: [held] * n)
    with pytest.raises(ValueError, match="held-out"):
        tune.main(tune.TuneArgs(policy="fl", budget=200, population=2, elite=1, scenarios=1, validation=1,
                                max_steps=20, out=None, progress=False))


@pytest.mark.parametrize("spec, name", [("observer-tuned", "observer"), ("fl-tuned", "fl"),
                                        ("observer-comp", "observer-comp"), ("fl-comp", "fl-comp")])
def test_shipped_tuned_settings_load_and_were_made_by_vfl_tune(spec, name):
    policy, compensate = name.removesuffix("-comp"), name.endswith("-comp")
    payload = json.loads((tune.PRETRAINED_DIR / f"{name}-tuned.json").read_text())
    assert payload["policy"] == policy and payload["budget"] >= 500_000
    assert bool(payload.get("compensate")) == compensate
    args = build_parser().parse_args(payload["command"].split()[1:])
    assert (args.policy, args.seed, args.budget) == (policy, payload["seed"], payload["budget"])
    assert args.compensate == compensate and bool(args.gap) == compensate  # tuned on the gap
    env = vfl_env.FollowTheLeaderVectorEnv(num_envs=2, sensing="pose")
    obs, _ = env.reset(seed=0)
    action, _ = make_policy(spec, env).predict(obs)
    assert action.shape == (2, 2) and np.all(np.abs(action) <= 1.0)


def test_compensated_tuning_draws_the_gap_and_builds_compensating_baselines(monkeypatch, tmp_path):
    """``--compensate --gap``: every scenario env carries a drawn gap inside the ranges, every candidate
    is built with ``compensate=True``, and the result says how to repeat it."""
    from baselines import ObserverLinearPolicy

    built, told = [], []
    real_env, real_from_env = vfl_env.FollowTheLeaderVectorEnv, ObserverLinearPolicy.from_env.__func__

    def recording_env(num_envs, **config):
        built.append(config)
        return real_env(num_envs=num_envs, **config)

    def recording_from_env(cls, env, compensate=False, **options):
        told.append(compensate)
        return real_from_env(cls, env, compensate=compensate, **options)

    monkeypatch.setattr(vfl_env, "FollowTheLeaderVectorEnv", recording_env)
    monkeypatch.setattr(ObserverLinearPolicy, "from_env", classmethod(recording_from_env))
    gap = {"latency_steps": (1, 3), "actuator_tau": (0.05, 0.2)}
    out = tmp_path / "observer-comp-tuned.json"
    result = tune.main(tune.TuneArgs(policy="observer", seed=0, budget=500, population=2, elite=1,
                                     scenarios=2, validation=1, max_steps=30, out=str(out), compensate=True,
                                     gap=gap, progress=False))
    assert built and told and all(told)
    for config in built:
        assert 1 <= config["latency_steps"] <= 3 and np.all((np.ravel(config["actuator_tau"]) >= 0.05) &
                                                          (np.ravel(config["actuator_tau"]) <= 0.2))
    assert result["compensate"] is True and "--compensate --gap latency_steps=1:3 actuator_tau=0.05:0.2" in \
        result["command"]
    again = build_parser().parse_args(result["command"].split()[1:])  # the command repeats the run
    from agents.cli.train import parse_gap

    assert again.compensate and parse_gap(again.gap) == gap
    loaded = tune.load_tuned("observer-comp", out)
    assert loaded.keys() == tune.policy_options("observer", result["settings"]).keys()
    np.testing.assert_equal(loaded, tune.policy_options("observer", result["settings"]))
    with pytest.raises(ValueError, match="'observer-comp', not 'observer'"):
        tune.load_tuned("observer", out)  # a compensated result is not the nominal baseline's


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="compensate"):
        tune.TuneArgs(compensate="yes").validate()
    with pytest.raises(ValueError, match="gap keyword 'wind'"):
        tune.TuneArgs(gap={"wind": (0, 1)}).validate()
    with pytest.raises(ValueError, match="policy must be one of .*got 'fl-bogus'"):
        tune.load_tuned("fl-bogus")
    with pytest.raises(ValueError, match="policy"):
        tune.TuneArgs(policy="pretrained").validate()
    with pytest.raises(ValueError, match="elite"):
        tune.TuneArgs(population=2, elite=3).validate()
    with pytest.raises(ValueError, match="budget"):
        tune.TuneArgs(budget=0).validate()


def _old_env(num_envs, config):
    distribution.check_training(config)
    return vfl_env.FollowTheLeaderVectorEnv(num_envs=num_envs, **config)


# the per-scenario scoring loop before agents.common.rollout, verbatim: the oracle of the batched one
def _scenario_scores(builders: list, scenario: distribution.Scenario, seeds: list[int], policy: str,
                     max_steps: int | None) -> tuple[np.ndarray, int]:
    """Per-candidate mean episode score on one scenario, and the env steps used."""
    from agents.benchmark.metrics import rms

    config = {**scenario.config(), **tune._ENV_KEYWORDS[policy]}
    if max_steps is not None:
        config["max_steps"] = max_steps
    n_c, n_s = len(builders), len(seeds)
    env = _old_env(n_c * n_s, config)
    policies = [b(env) for b in builders]
    obs, info = env.reset(seed=[int(s) for c in range(n_c) for s in seeds])
    horizon, dt = env.config.horizon, env.config.dt
    rows = n_c * n_s
    err = np.full((rows, horizon + 1), np.nan)
    err[:, 0] = info["formation_error"]
    rate_sq, n_rate = np.zeros(rows), np.zeros(rows)
    last = np.full((rows, 2), np.nan)
    live, failed, steps = np.ones(rows, dtype=bool), np.zeros(rows, dtype=bool), 0
    states = [None] * n_c
    for k in range(horizon):
        action = np.zeros((rows, 2), dtype=np.float32)
        for c, pol in enumerate(policies):
            sl = slice(c * n_s, (c + 1) * n_s)
            a, states[c] = pol.predict(obs[sl], states[c], episode_start=np.full(n_s, k == 0))
            action[sl] = np.clip(np.asarray(a, dtype=np.float32).reshape(n_s, 2), -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(action)
        steps += int(live.sum())
        if k > 0:
            rate_sq[live] += np.sum(((action[live] - last[live]) / dt) ** 2, axis=-1)
            n_rate[live] += 1
        last = action.astype(float)
        err[live, k + 1] = info["formation_error"][live]
        done = (terminated | truncated) & live
        failed |= done & terminated
        live &= ~done
        if not live.any():
            break
    env.close()
    t = np.arange(horizon + 1) * dt
    scores = np.empty(rows)
    for i in range(rows):
        ok = np.isfinite(err[i])
        action_rate = math.sqrt(rate_sq[i] / n_rate[i]) if n_rate[i] else 0.0
        scores[i] = (rms(t[ok], err[i, ok]) + tune.ACTION_RATE_WEIGHT * action_rate
                     + tune.FAILURE_PENALTY * failed[i])
    return scores.reshape(n_c, n_s).mean(axis=1), steps




@pytest.mark.parametrize("policy", ["observer", "fl"])
def test_one_batched_rollout_scores_as_the_per_scenario_loop(policy):
    """score_settings (all scenarios x candidates x seeds in one rollout) against the loop it replaced,
    bit for bit, with candidates at the search space's corners (for controller 1, some episodes end
    early)."""
    space = tune.SEARCH_SPACES[policy]
    choices = [dict(zip(space.choice_names, values)) for values in zip(*space.choices)]
    cands = [None, {**dict(zip(space.names, space.low)), **choices[-1]},
             {**dict(zip(space.names, space.high)), **choices[0]}]
    scenarios = distribution.sample_scenarios(4, seed=3)
    seeds = [0, 1]
    builders = [tune._builder(policy, c) for c in cands]
    old = [_scenario_scores(builders, sc, seeds, policy, 300) for sc in scenarios]
    new, steps = tune.score_settings(policy, cands, scenarios, seeds, 300)
    assert np.array_equal(new, sum(s for s, _ in old) / len(scenarios))
    assert steps == sum(n for _, n in old)
    if policy == "fl":  # controller 1's corner designs lose the leader in some episodes
        assert steps < len(cands) * len(seeds) * len(scenarios) * 300
