"""vfl tune: reproducible from its seed, and blind to every held-out maneuver and slot."""

from __future__ import annotations

import json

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
    monkeypatch.setattr(distribution, "sample_scenarios", lambda n, seed=0: [held] * n)
    with pytest.raises(ValueError, match="held-out"):
        tune.main(tune.TuneArgs(policy="fl", budget=200, population=2, elite=1, scenarios=1, validation=1,
                                max_steps=20, out=None, progress=False))


@pytest.mark.parametrize("spec", ["observer-tuned", "fl-tuned"])
def test_shipped_tuned_settings_load_and_were_made_by_vfl_tune(spec):
    policy = spec.removesuffix("-tuned")
    payload = json.loads((tune.PRETRAINED_DIR / f"{policy}-tuned.json").read_text())
    assert payload["policy"] == policy and payload["budget"] >= 500_000
    args = build_parser().parse_args(payload["command"].split()[1:])
    assert (args.policy, args.seed, args.budget) == (policy, payload["seed"], payload["budget"])
    env = vfl_env.FollowTheLeaderVectorEnv(num_envs=2, sensing="pose")
    obs, _ = env.reset(seed=0)
    action, _ = make_policy(spec, env).predict(obs)
    assert action.shape == (2, 2) and np.all(np.abs(action) <= 1.0)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="policy"):
        tune.TuneArgs(policy="pretrained").validate()
    with pytest.raises(ValueError, match="elite"):
        tune.TuneArgs(population=2, elite=3).validate()
    with pytest.raises(ValueError, match="budget"):
        tune.TuneArgs(budget=0).validate()
