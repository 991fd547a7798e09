"""The training-side validation score (agents.training.validation): a curve, the best model, no
held-out scenario."""

import csv

import numpy as np
import pytest
import torch

from agents.benchmark.distribution import HELD_OUT_MANEUVERS, is_held_out_slot
from agents.policies.sb3 import SB3Policy
from agents.training.train import main
from agents.training.validation import (
    COLUMNS,
    VALIDATION_SEED,
    check_disjoint,
    validation_configs,
    validation_scenarios,
)
from vfl_env.sim.maneuvers import RandomManeuver


def test_validation_writes_the_curve_keeps_the_best_and_leaves_training_alone(tmp_path, tiny_args, tiny_run,
                                                                               monkeypatch):
    import vfl_env

    seen = []  # every env config built during the run: the training envs and the validation episodes
    original = vfl_env.FollowTheLeaderVectorEnv

    class Spy(original):
        def __init__(self, *args, **config):
            seen.append(config)
            super().__init__(*args, **config)

    monkeypatch.setattr(vfl_env, "FollowTheLeaderVectorEnv", Spy)
    main(tiny_args(tmp_path, val_freq=128, val_episodes=2))  # tiny_run's settings, with validation
    with open(tmp_path / "validation.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == COLUMNS
    assert [int(r["env_steps"]) for r in rows] == [128, 256]  # every 128 steps, and at the end
    for r in rows:
        assert np.isfinite(float(r["rms_noise0"])) and np.isfinite(float(r["rms_noise1"]))
        assert 0 <= int(r["lost"]) <= 4 and int(r["best"]) in (0, 1)
    assert int(rows[0]["best"]) == 1
    episodes = (tmp_path / "validation_episodes.csv").read_text().splitlines()
    assert episodes[0] == "env_steps,noise_std,episode,rms,lost" and len(episodes) == 1 + 2 * 4
    assert np.isfinite(float(rows[0]["log_std_v"])) and float(rows[0]["ret_std"]) > 0
    # 2 scenarios x 2 noise levels per validation, twice; no config a held-out maneuver or slot
    validation = [c for c in seen if c.get("dropout") == 0.0 and c.get("noise_std") in (0.0, 1.0)]
    assert len(validation) >= 8 and len(seen) > len(validation)
    assert all(isinstance(c["maneuver"], RandomManeuver) and not is_held_out_slot(c["desired"]) for c in seen)
    best = SB3Policy.load(tmp_path / "best")
    assert best.history_length == 4 and (tmp_path / "best" / "best.json").is_file()
    # scoring draws from no global generator: the run trains exactly as the same run without validation
    pa = SB3Policy.load(tmp_path).model.policy.state_dict()
    pb = SB3Policy.load(tiny_run[0]).model.policy.state_dict()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_the_validation_set_is_training_distribution_only():
    scenarios = validation_scenarios(300)
    for noise in (0.0, 1.0):
        for config in validation_configs(scenarios, noise):
            assert isinstance(config["maneuver"], RandomManeuver)
            assert config["maneuver"] not in HELD_OUT_MANEUVERS and not is_held_out_slot(config["desired"])
            assert config["noise_std"] == noise and config["dropout"] == 0.0
    assert validation_scenarios(4) == validation_scenarios(4)  # fixed: the same set at every evaluation


def test_a_validation_seed_that_a_training_draw_uses_is_refused():
    for run_seed in range(5):  # 2M steps of 64 envs: at most 31251 draws
        check_disjoint(VALIDATION_SEED, run_seed, 2_000_000 // 64 + 1)
    with pytest.raises(ValueError, match="training draw 7 of run seed 1"):
        check_disjoint(1_000_007, 1, 100)


@pytest.mark.parametrize("changes, match", [({"val_freq": -1}, "val_freq must be an integer >= 0"),
                                            ({"val_freq": 100, "val_episodes": 0}, "val_episodes must be"),
                                            ({"val_freq": 100, "env": "formation"}, "env='single' only")])
def test_bad_validation_settings_are_refused_before_any_work(tmp_path, tiny_args, changes, match):
    with pytest.raises(ValueError, match=match):
        main(tiny_args(tmp_path / "run", **changes))
    assert not (tmp_path / "run").exists()


def test_the_batched_score_is_the_benchmarks(tiny_run):
    """One batched rollout of all validation episodes scores as agents.benchmark.harness.run does, episode by
    episode."""
    from agents.benchmark.harness import run
    from agents.training.validation import EPISODE_SEED, score_policy

    scenarios = validation_scenarios(3)
    fast = score_policy(SB3Policy.load(tiny_run[0]), scenarios)
    slow = []
    for noise in (0.0, 1.0):
        for i, config in enumerate(validation_configs(scenarios, noise)):
            config = dict(config)
            maneuver, slot = config.pop("maneuver"), config.pop("desired")
            config.pop("noise_std")
            bench = run([f"sb3:{tiny_run[0]}"], [("v", maneuver)], seeds=[EPISODE_SEED + i],
                        noise_levels=[noise], slots=[slot], progress=False, **config)
            slow.append(bench.records[0]["rms"])
    np.testing.assert_allclose(fast["episodes"], slow, rtol=1e-4)


def test_a_resumed_run_keeps_the_rows_and_the_best_up_to_its_checkpoint(tmp_path):
    from agents.training.validation import ValidationCallback, _csv_text

    def row(steps, score, lost=0):
        return {k: 0.0 for k in COLUMNS} | {"env_steps": steps, "score": score, "lost": lost, "best": 0}

    (tmp_path / "validation.csv").write_text(_csv_text([row(100, 0.5), row(200, 0.2, lost=1), row(300, 0.3),
                                                        row(400, 0.1)]))
    callback = ValidationCallback(100, tmp_path, validation_scenarios(1))
    callback.restore(300)  # the checkpoint at 300: the row at 400 is redone
    assert [r["env_steps"] for r in callback.rows] == [100, 200, 300]
    assert callback.best["env_steps"] == 300  # fewest lost first, then the lowest score


def test_scoring_a_finished_formation_run_after_the_fact_ends_with_its_own_model(tmp_path, tiny_args):
    """python -m agents.training.validation RUN: the checkpoints, then model.zip, the model the run ships
    (a --env formation run has no --val-freq: its follower is scored alone)."""
    from agents.training.validation import score_checkpoints, score_policy, validation_scenarios

    run = tmp_path / "run"
    summary = main(tiny_args(run, env="formation", n_followers=2, total_timesteps=512, checkpoint_freq=256))
    rows = score_checkpoints(run, episodes=2)
    assert [r["env_steps"] for r in rows] == [256, summary["total_timesteps"]]
    assert summary["total_timesteps"] > 256
    own = score_policy(SB3Policy.load(run / "model.zip"), validation_scenarios(2), obs_config={
        "sensing": "pose", "leader_velocity": "hidden"})
    assert rows[-1]["score"] == own["score"]
    assert [int(r["env_steps"]) for r in csv.DictReader((run / "validation.csv").open())] == [256, rows[-1][
        "env_steps"]]
    episodes = list(csv.DictReader((run / "validation_episodes.csv").open()))  # the learning curves' file
    assert len(episodes) == 2 * 2 * 2  # 2 models x 2 scenarios x 2 noise levels
    last = [float(r["rms"]) for r in episodes if int(r["env_steps"]) == rows[-1]["env_steps"]]
    assert np.allclose(last, own["episodes"], rtol=1e-5)
