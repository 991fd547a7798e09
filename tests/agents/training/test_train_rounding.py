"""vfl train says, before training, when SB3 will round --total-timesteps up to whole rollouts; the
run summary carries its provenance."""

from types import SimpleNamespace

from agents.training.train import main, planned_timesteps


def test_planned_timesteps_whole_rollouts_and_train_freq():
    ppo = SimpleNamespace(n_envs=64, n_steps=128)
    assert planned_timesteps(ppo, 4096) == (8192, "whole rollouts of n_steps 128 x 64 envs = 8,192 steps")
    assert planned_timesteps(ppo, 8192)[0] == 8192 and planned_timesteps(ppo, 8193)[0] == 16384
    assert planned_timesteps(ppo, 10_000, done=8192)[0] == 16384  # a resumed run, from a rollout boundary
    step = SimpleNamespace(value="step")
    sac = SimpleNamespace(n_envs=4, train_freq=SimpleNamespace(frequency=3, unit=step))
    assert planned_timesteps(sac, 13)[0] == 24
    by_episode = SimpleNamespace(n_envs=4, train_freq=SimpleNamespace(frequency=1,
                                                                      unit=SimpleNamespace(value="episode")))
    assert planned_timesteps(by_episode, 13) == (13, "")


def test_the_rounding_is_said_before_training(tmp_path, tiny_args, capsys, monkeypatch):
    from stable_baselines3 import PPO

    said = []
    learn = PPO.learn

    def spy(self, *args, **kwargs):
        said.append(capsys.readouterr().err)  # what stderr holds when training starts
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(PPO, "learn", spy)
    summary = main(tiny_args(tmp_path / "a", total_timesteps=200))  # rollouts of 64 steps x 2 envs
    assert summary["total_timesteps"] == 256
    assert ("vfl train: total_timesteps 200 rounds up to 256 env steps (whole rollouts of n_steps 64 x "
            "2 envs = 128 steps); a progress bar ends at 256/200") in said[0]
    prov = summary["provenance"]
    assert prov["vfl_env"] and "torch" in prov["packages"] and prov["machine"]["cpu_count"] >= 1
    main(tiny_args(tmp_path / "b", total_timesteps=128))
    assert "rounds up" not in capsys.readouterr().err  # a whole rollout: nothing to say
