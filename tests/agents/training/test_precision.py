"""Recipe options of agents.training.precision: a reward term sharp near zero error, a frozen normaliser."""

import numpy as np
import pytest

from agents.policies.sb3 import SB3Policy
from agents.training.precision import FreezeNormalizer, VecPrecisionReward
from agents.training.scenario_env import ScenarioVecEnv
from agents.training.train import main


def test_the_precision_term_adds_weight_exp_of_minus_error_over_scale():
    plain, bonus = ScenarioVecEnv(2, 2, seed=3), VecPrecisionReward(ScenarioVecEnv(2, 2, seed=3), 2.0, 0.05)
    for venv in (plain, bonus):
        venv.seed(0)
        venv.reset()
    actions = np.full((4, 2), 0.3)
    for _ in range(5):
        plain.step_async(actions)
        bonus.step_async(actions)
        _, r0, _, infos = plain.step_wait()
        _, r1, _, _ = bonus.step_wait()
        e = np.array([i["formation_error"] for i in infos])
        np.testing.assert_allclose(r1 - r0, 2.0 * np.exp(-e / 0.05), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("weight, scale, match", [(-1.0, 0.05, "precision_weight"),
                                                  (1.0, 0.0, "precision_scale")])
def test_bad_precision_settings_are_refused(weight, scale, match):
    with pytest.raises(ValueError, match=match):
        VecPrecisionReward(ScenarioVecEnv(1, 1), weight, scale)
    with pytest.raises(ValueError, match="freeze_normalizer_at"):
        FreezeNormalizer(0)


def test_a_frozen_normaliser_stops_counting_and_the_bonus_trains(tmp_path, tiny_args):
    overrides = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "freeze_normalizer_at": 128,
                 "precision_weight": 1.0}
    main(tiny_args(tmp_path, total_timesteps=384, overrides=overrides))
    policy = SB3Policy.load(tmp_path)
    # the first reset (2 envs) and the first rollout (2 x 64 steps), then frozen for two more rollouts
    assert policy.normalizer.obs_rms.count == pytest.approx(2 + 128 + 1e-4)
    assert policy.meta["precision_weight"] == 1.0


def test_the_precision_reward_trains_beside_the_eval_callback(tmp_path, tiny_args):
    """The eval env mirrors the training env's wrapper chain (SB3 syncs VecNormalize along it): with the
    precision reward and --eval-freq the run used to fail in sync_envs_normalization."""
    overrides = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "precision_weight": 1.0}
    main(tiny_args(tmp_path, total_timesteps=256, overrides=overrides, eval_freq=128, eval_episodes=1,
                   eval_max_steps=20))
    assert (tmp_path / "eval" / "evaluations.npz").is_file()
