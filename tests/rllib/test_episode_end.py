"""The PettingZoo wrapper ends an episode when no follower is left, however the last ones ended."""

from __future__ import annotations

import pytest

pytest.importorskip("ray.rllib", reason="Ray RLlib is not installed (the rllib extra: make test-rllib)")

from agents.training.rllib.env import FormationPettingZooEnv, env_config, make_pettingzoo_env  # noqa: E402
from vfl_env import formation_v1  # noqa: E402


def test_collision_in_the_truncation_step_ends_the_episode():
    env = formation_v1.parallel_env(n_followers=2, formation="wedge", max_cycles=1)
    wrapped = FormationPettingZooEnv(env)
    z, r_min = env.config.zeta, env.config.r_min
    # follower_0 starts just behind the leader and drives at it at full speed: it collides in step 1,
    # the step in which follower_1 reaches max_cycles=1
    start = [[1.02 * r_min * z, 0.0, 0.0], [1.5 * z, 1.0 * z, 0.0]]
    wrapped.reset(seed=0, options={"relative_state": start})
    _, _, term, trunc, _ = wrapped.step({"follower_0": [1.0, 0.0], "follower_1": [0.0, 0.0]})
    assert term["follower_0"] and not term["follower_1"] and trunc["follower_1"]
    assert term["__all__"] and not trunc["__all__"]  # the stock wrapper sets neither here
    assert not env.agents


def _config(**extra):
    return env_config(n_followers=3, formation="chain", sensing="pose", leader_velocity="hidden", **extra)


def test_the_creator_plays_every_training_scenario_in_turn():
    from agents.training.rllib.env import SCENARIOS, training_groups

    env = make_pettingzoo_env(_config(seed=3))
    groups = training_groups(_config(seed=3)["scenario_seed"])
    assert len(groups) == SCENARIOS
    seen = []
    for e in range(SCENARIOS + 1):
        obs, _ = env.reset(seed=0 if e == 0 else None)
        assert sorted(obs) == ["follower_0", "follower_1", "follower_2"]
        c = env.par_env.config
        seen.append((c.maneuver, c.noise_std, c.dt))
    assert seen[:-1] == [(g["maneuver"], g["noise_std"], g["dt"]) for g in groups]
    assert seen[-1] == seen[0]


def test_the_training_scenarios_are_the_sb3_formation_runs_and_hold_no_held_out_slot():
    """Before, every link sat at the formation's default slot: the paper's, which is held out."""
    from agents.benchmark.distribution import check_training, is_held_out_slot
    from agents.training.args import TrainArgs
    from agents.training.build import formation_scenarios
    from agents.training.rllib.env import training_groups
    from agents.training.zoo import load_hyperparams

    args = TrainArgs(env="formation", seed=3)
    hp = load_hyperparams("ppo", "formation")
    sb3 = [config for _copies, config in formation_scenarios(args, int(hp["n_envs"]), hp)]
    groups = training_groups(_config(seed=3)["scenario_seed"])
    assert groups == sb3
    assert training_groups(_config(seed=4)["scenario_seed"]) != groups  # the seed picks them
    for g in groups:
        check_training(g)
        assert not is_held_out_slot(g["desired"])
    env = make_pettingzoo_env(_config(seed=3))
    for e in range(len(groups)):
        env.reset(seed=0 if e == 0 else None)
        slots = env.par_env.config.desired  # every link's slot
        assert not is_held_out_slot(slots), slots


def test_the_creator_is_reproducible_from_the_seed():
    import numpy as np

    first = []
    for _ in range(2):
        env = make_pettingzoo_env(_config())
        runs = [env.reset(seed=5 if e == 0 else None)[0]["follower_0"] for e in range(3)]
        first.append(np.stack(runs))
    np.testing.assert_array_equal(first[0], first[1])
    assert not np.array_equal(first[0][0], first[0][1])  # another episode, another start


def test_evaluation_config_has_one_group():
    env = make_pettingzoo_env(_config(train=False, config={"maneuver": "paper"}))
    assert len(env.envs) == 1 and env.par_env.config.maneuver is not None


def test_the_single_env_trains_at_the_first_training_scenario_not_the_held_out_default_slot():
    from agents.benchmark.distribution import check_training, is_held_out_slot
    from agents.training.rllib.env import training_groups
    from agents.training.rllib.train import RLlibTrainArgs, single_env_config

    config = single_env_config(RLlibTrainArgs(env="single", seed=2))
    first = training_groups(_config(seed=2)["scenario_seed"])[0]
    assert config["desired"] == first["desired"] and config["dt"] == first["dt"]
    assert config["maneuver"] == "random" and not is_held_out_slot(config["desired"])
    check_training({k: v for k, v in config.items() if k not in ("sensing", "leader_velocity")})
