import pytest

from agents.training.zoo import read_entry

pytest.importorskip("torch")


def test_zoo_strings_and_wrappers_become_the_trainer_keys():
    import torch.nn as nn

    hp = read_entry({
        "n_envs": 8, "n_steps": 128,
        "policy_kwargs": "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)",
        "normalize": "dict(norm_obs=True, norm_reward=True)",
        "env_wrapper": [{"agents.policies.wrappers.FeatureObservation": {"features": "slot_error"}},
                        {"agents.policies.wrappers.HistoryObservation": {"length": 3}}],
        "vec_env_wrapper": [{"agents.training.shaping.VecRewardShaping": {"action_rate_weight": 0.005,
                                                                 "failure_penalty": 25.0}}],
        "noise_type": "normal", "noise_std": 0.1,
    }, {"scenarios": {"envs_per_group": 4}})
    assert hp["policy_kwargs"] == {"net_arch": [64, 64], "activation_fn": nn.Tanh, "log_std_init": -1.0}
    assert hp["normalize"] == {"norm_obs": True, "norm_reward": True}
    assert (hp["features"], hp["history"]) == ("slot_error", 3)
    assert (hp["action_rate_weight"], hp["failure_penalty"]) == (0.005, 25.0)
    assert hp["action_noise_std"] == 0.1 and hp["scenarios"] == {"envs_per_group": 4}
    assert hp["n_steps"] == 128 and "env_wrapper" not in hp and "noise_type" not in hp


@pytest.mark.parametrize("entry, match", [
    ({"env_wrapper": "gymnasium.wrappers.FrameStackObservation"}, "knows"),
    ({"env_wrapper": [{"agents.policies.wrappers.HistoryObservation": {"frames": 4}}]}, "takes"),
    ({"policy_kwargs": "__import__('os')"}, "policy_kwargs"),
    ({"noise_type": "ornstein-uhlenbeck", "noise_std": 0.1}, "noise_type"),
])
def test_what_vfl_train_cannot_build_is_refused_by_name(entry, match):
    with pytest.raises(ValueError, match=match):
        read_entry(entry)
