"""The SB3 VecEnv adapters: SB3's API, terminal observations, TimeLimit.truncated, seeding."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import VecCheckNan, VecEnv

from agents.training.vec import FormationVectorAdapter, ParallelEnvAdapter, VectorEnvAdapter
from vfl_env import FollowTheLeaderVectorEnv, FormationVectorEnv, formation_v1
from vfl_env.sim.end_reason import EndReason


def _vector(n=2, **config):
    return FollowTheLeaderVectorEnv(num_envs=n, autoreset_mode=AutoresetMode.SAME_STEP, **config)


def _check_vec_env_api(venv: VecEnv, steps: int = 30) -> None:
    """SB3's VecEnv contract, as SB3's own check_env checks it for a gym.Env."""
    check_for_correct_spaces(venv, venv.observation_space, venv.action_space)
    venv = VecCheckNan(venv, raise_exception=True)
    venv.seed(0)
    obs = venv.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (venv.num_envs,) + venv.observation_space.shape
    assert obs.dtype == venv.observation_space.dtype
    assert all(venv.observation_space.contains(o) for o in obs)
    for _ in range(steps):
        actions = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
        obs, rewards, dones, infos = venv.step(actions)
        assert obs.shape == (venv.num_envs,) + venv.observation_space.shape
        assert obs.dtype == venv.observation_space.dtype
        assert rewards.shape == (venv.num_envs,) and np.issubdtype(rewards.dtype, np.floating)
        assert dones.shape == (venv.num_envs,) and dones.dtype == np.bool_
        assert isinstance(infos, list) and len(infos) == venv.num_envs
        for done, info in zip(dones, infos):
            assert isinstance(info, dict)
            if done:
                assert "terminal_observation" in info and "TimeLimit.truncated" in info
                assert venv.observation_space.contains(info["terminal_observation"])


def test_vector_adapter_passes_sb3_api_and_trains():
    venv = VectorEnvAdapter([_vector(2, max_steps=7), _vector(1, max_steps=7, desired=(1.5, -1.0))])
    assert venv.num_envs == 3
    _check_vec_env_api(venv)
    PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu").learn(48)


def test_vector_adapter_time_limit_is_truncation_with_terminal_observation():
    venv = VectorEnvAdapter(_vector(2, max_steps=5))
    venv.seed(3)
    venv.reset()
    zero = np.zeros((2, 2), dtype=np.float32)
    for _ in range(4):
        _, _, dones, infos = venv.step(zero)
        assert not dones.any() and "terminal_observation" not in infos[0]
    obs, _, dones, infos = venv.step(zero)
    assert dones.all()
    for i in range(2):
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["end_reason"] == EndReason.TIME_LIMIT
        assert not np.array_equal(infos[i]["terminal_observation"], obs[i])  # obs is the new episode's


def test_vector_adapter_termination_is_not_truncation():
    # drive straight backwards: the leader gets out of sight, a real termination
    venv = VectorEnvAdapter(_vector(1, r_max=2.2))
    venv.seed(0)
    venv.reset()
    back = np.array([[-1.0, 0.0]], dtype=np.float32)
    for _ in range(200):
        _, _, dones, infos = venv.step(back)
        if dones[0]:
            break
    assert dones[0]
    assert infos[0]["TimeLimit.truncated"] is False
    assert infos[0]["end_reason"] == EndReason.LOST_SIGHT


def test_vector_adapter_refuses_next_step_autoreset_and_mismatched_spaces():
    with pytest.raises(ValueError, match="SAME_STEP"):
        VectorEnvAdapter(FollowTheLeaderVectorEnv(num_envs=1))
    with pytest.raises(ValueError, match="single_observation_space"):
        VectorEnvAdapter([_vector(1), _vector(1, leader_velocity="known")])


def test_vector_adapter_seeds_each_sub_env():
    a = VectorEnvAdapter([_vector(2), _vector(2)])
    a.seed(5)
    obs = a.reset()
    ref = _vector(4)
    ref_obs, _ = ref.reset(seed=[5, 6, 7, 8])
    np.testing.assert_array_equal(obs, ref_obs)


def _copies(n, **config):
    return [formation_v1.parallel_env(n_followers=3, **config) for _ in range(n)]


def test_parallel_adapter_passes_sb3_api_and_trains():
    venv = ParallelEnvAdapter(_copies(2, max_steps=6))
    assert venv.num_envs == 6
    _check_vec_env_api(venv)
    PPO("MlpPolicy", venv, n_steps=8, batch_size=16, n_epochs=1, seed=0, device="cpu").learn(48)


def test_parallel_adapter_keeps_time_limit_truncated():
    venv = ParallelEnvAdapter(_copies(1, max_steps=4))
    venv.seed(0)
    venv.reset()
    for _ in range(3):
        _, _, dones, _ = venv.step(np.zeros((3, 2), dtype=np.float32))
        assert not dones.any()
    _, _, dones, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
    assert dones.all()
    assert all(info["TimeLimit.truncated"] is True for info in infos)


def test_parallel_adapter_ends_the_copy_when_one_agent_ends():
    # follower_2 reverses until it loses sight of follower_1; the others keep still
    venv = ParallelEnvAdapter(_copies(2, r_max=2.2))
    venv.seed(0)
    venv.reset()
    actions = np.zeros((6, 2), dtype=np.float32)
    actions[2] = actions[5] = (-1.0, 0.0)
    for _ in range(200):
        obs, _, dones, infos = venv.step(actions)
        if dones.any():
            break
    assert dones.all()  # both copies' follower_2 end in the same step: every slot ends
    for c in range(2):
        ended, alive = infos[3 * c + 2], infos[3 * c]
        assert ended["TimeLimit.truncated"] is False and ended["end_reason"] == EndReason.LOST_SIGHT
        assert alive["TimeLimit.truncated"] is True  # still alive: bootstrapped, not failed
        assert "terminal_observation" in alive
    assert all(len(env.agents) == 3 for env in venv.copies)  # reset in the same step


def test_parallel_adapter_copies_are_seeded_apart():
    venv = ParallelEnvAdapter(_copies(2))
    assert venv.seed(0) == [0, 1]
    obs = venv.reset()
    assert not np.array_equal(obs[:3], obs[3:])  # copies do not run in lockstep
    ref = formation_v1.parallel_env(n_followers=3)
    ref_obs, _ = ref.reset(seed=1)
    np.testing.assert_array_equal(obs[3:], np.stack([ref_obs[a] for a in ref.possible_agents]))
    with pytest.raises(ValueError, match="distinct"):
        env = formation_v1.parallel_env(n_followers=2)
        ParallelEnvAdapter([env, env])


def test_parallel_adapter_same_seed_same_parameters():
    def train():
        venv = ParallelEnvAdapter(_copies(2, max_steps=10))
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
        model.learn(96)
        return [p.detach().clone() for p in model.policy.parameters()]

    a, b = train(), train()
    assert all((x == y).all() for x, y in zip(a, b))


def _formation(b, n=3, **config):
    return FormationVectorEnv(num_envs=b, n_followers=n, autoreset_mode=AutoresetMode.SAME_STEP, **config)


def test_formation_adapter_passes_sb3_api_and_trains():
    venv = FormationVectorAdapter([_formation(2, max_steps=6), _formation(1, max_steps=6, formation="wedge")])
    assert venv.num_envs == 9
    _check_vec_env_api(venv)
    PPO("MlpPolicy", venv, n_steps=8, batch_size=24, n_epochs=1, seed=0, device="cpu").learn(72)


@pytest.mark.parametrize("formation", ["chain", "wedge"])
def test_formation_adapter_equals_parallel_adapter_slot_for_slot(formation):
    # noisy copies, time limits, and follower_1 backing away so that copies end early (episode rule)
    config = {"formation": formation, "maneuver": "random", "noise_std": 1.0, "dropout": 0.1,
              "max_steps": 30, "start_spread": (0.8, 0.8, 1.0)}
    fast = FormationVectorAdapter([_formation(2, **config), _formation(1, **config)])
    slow = ParallelEnvAdapter(_copies(3, **config))
    fast.seed(5), slow.seed(5)
    np.testing.assert_array_equal(fast.reset(), slow.reset())
    rng = np.random.default_rng(0)
    ends = {True: 0, False: 0}
    for _ in range(120):
        actions = rng.uniform(-1, 1, (9, 2)).astype(np.float32)
        actions[1::3, 0] = -1.0
        fast_obs, fast_rew, fast_done, fast_info = fast.step(actions)
        so, sr, sd, si = slow.step(actions)
        np.testing.assert_array_equal(fast_obs, so)
        np.testing.assert_array_equal(fast_rew, sr)
        np.testing.assert_array_equal(fast_done, sd)
        for i in np.flatnonzero(fast_done):
            assert fast_info[i]["TimeLimit.truncated"] == si[i]["TimeLimit.truncated"]
            np.testing.assert_array_equal(fast_info[i]["terminal_observation"], si[i]["terminal_observation"])
            np.testing.assert_array_equal(fast_info[i]["relative_state"], si[i]["relative_state"])
            ends[fast_info[i]["TimeLimit.truncated"]] += 1
    assert ends[True] > 0 and ends[False] > 0  # both kinds of ending were compared


def test_formation_adapter_ends_the_copy_when_one_agent_ends():
    venv = FormationVectorAdapter(_formation(2, r_max=2.2))
    venv.seed(0)
    venv.reset()
    actions = np.zeros((6, 2), dtype=np.float32)
    actions[2] = actions[5] = (-1.0, 0.0)
    for _ in range(200):
        _, _, dones, infos = venv.step(actions)
        if dones.any():
            break
    assert dones.all()
    for c in range(2):
        ended, alive = infos[3 * c + 2], infos[3 * c]
        assert ended["TimeLimit.truncated"] is False and alive["TimeLimit.truncated"] is True
        assert "terminal_observation" in alive and ended["agent_mask"] == np.False_
    assert venv.envs[0].agent_mask.all()  # reset in the same step
    assert venv.envs[0].world.steps.tolist() == [0, 0]


def test_formation_adapter_refuses_next_step_and_mismatched_envs():
    with pytest.raises(ValueError, match="SAME_STEP"):
        FormationVectorAdapter(FormationVectorEnv(num_envs=2))
    with pytest.raises(ValueError, match="n_followers"):
        FormationVectorAdapter([_formation(1, n=2), _formation(1, n=3)])
    with pytest.raises(ValueError, match="single_observation_space"):
        FormationVectorAdapter([_formation(1), _formation(1, sensing="position")])
    with pytest.raises(ValueError, match="FormationVectorEnv"):
        FormationVectorAdapter(_vector(2))


def test_formation_adapter_same_seed_same_parameters():
    def train():
        venv = FormationVectorAdapter(_formation(2, max_steps=10))
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
        model.learn(96)
        return [p.detach().clone() for p in model.policy.parameters()]

    a, b = train(), train()
    assert all((x == y).all() for x, y in zip(a, b))


def test_vfl_train_formation_runs_on_the_batched_adapter():
    from agents.training.train import HELD_OUT, TrainArgs, make_eval_env, make_train_env

    args = TrainArgs(env="formation", n_followers=2, formation="wedge")
    venv = make_train_env(args, 5)
    assert isinstance(venv, FormationVectorAdapter) and venv.num_envs == 10
    assert sum(env.num_envs for env in venv.envs) == 5 and venv.envs[0].config.formation == "wedge"
    evaluation = make_eval_env(args)
    assert isinstance(evaluation, FormationVectorAdapter) and evaluation.num_envs == 2 * len(HELD_OUT)
