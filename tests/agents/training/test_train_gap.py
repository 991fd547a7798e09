"""vfl train --gap: domain randomisation over the reality gap through the training env, stored in
train_args.json for --resume; bad ranges refused before any work."""

import json

import pytest

from agents.cli.train import parse_gap
from agents.training.train import check_resume, main
from vfl_env import make_config


def _has_gap() -> bool:
    try:
        make_config(latency_steps=1)
    except TypeError:
        return False
    return True


needs_gap = pytest.mark.skipif(not _has_gap(), reason="the reality-gap env keywords (latency_steps, ...) are "
                               "not in vfl_env yet: vfl_env.make_config(latency_steps=1) raises TypeError")


def _cli(argv):
    from agents.cli import main as cli

    return cli(["train", *argv])


@pytest.mark.parametrize("items, message", [
    (["latency_steps"], r"^--gap takes NAME=LOW:HIGH \(e.g. latency_steps=0:4\), got 'latency_steps'$"),
    (["latency_steps=4"], r"^--gap takes NAME=LOW:HIGH .*got 'latency_steps=4'$"),
    (["slip_std=0:0.1:0.2"], r"^--gap takes NAME=LOW:HIGH .*got 'slip_std=0:0.1:0.2'$"),
    (["slip_std=a:b"], r"^--gap takes NAME=LOW:HIGH .*got 'slip_std=a:b'$"),
    (["slip_std=0:0.1", "slip_std=0:0.2"], r"^--gap gives 'slip_std' twice \('slip_std=0:0.2'\)"),
    (["bogus=0:1"], r"^--gap 'bogus=0:1': gap keyword 'bogus' is not one the distribution draws; allowed: "),
    (["latency_steps=0:1.5"], r"^--gap 'latency_steps=0:1.5': gap latency_steps must be a range "
                              r"\(low, high\) of finite integers"),
])
def test_gap_flag_refusals(items, message):
    with pytest.raises(ValueError, match=message):
        parse_gap(items)


def test_the_cli_refuses_a_bad_gap_before_any_work(tmp_path):
    with pytest.raises(SystemExit, match=r"^vfl train: --gap 'bogus=0:1': gap keyword 'bogus' is not one"):
        _cli(["--gap", "bogus=0:1", "--save-dir", str(tmp_path / "run"), "--no-progress"])
    assert not (tmp_path / "run").exists()


def test_resume_refuses_another_gap(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    stored = {"gap": {"latency_steps": [0, 4]}, "seed": 0}
    (run / "train_args.json").write_text(json.dumps({"args": stored, "summary": None}))
    assert check_resume(run, {"gap": {"latency_steps": (0, 4)}})["gap"] == {"latency_steps": [0, 4]}
    with pytest.raises(ValueError, match=r'--gap \{"latency_steps": \[0, 2\]\} differs from its '
                                         r'\{"latency_steps": \[0, 4\]\} \(drop the flag\)'):
        check_resume(run, {"gap": {"latency_steps": (0, 2)}})


@needs_gap
def test_gap_needs_the_single_env_of_the_sb3_backend(tmp_path):
    with pytest.raises(SystemExit, match=r"^vfl train: --gap is drawn per scenario of the single-follower "
                                         r"training distribution: it needs --backend sb3 --env single, got "
                                         r"--backend sb3 --env formation$"):
        _cli(["--gap", "latency_steps=0:4", "--env", "formation", "--save-dir", str(tmp_path / "r")])


@needs_gap
def test_the_training_env_draws_the_gap_and_train_args_json_keeps_it(tmp_path, tiny_args, monkeypatch):
    import agents.training.scenario_env as scenario_env
    from agents.training.scenario_env import ScenarioVecEnv

    venv = ScenarioVecEnv(groups=3, envs_per_group=2, seed=1, gap={"latency_steps": (0, 4),
                                                                   "actuator_tau": (0.0, 0.3)})
    for scenario, env in zip(venv.scenarios, venv.envs):
        drawn = dict(scenario.gap)
        assert env.config.latency_steps == drawn["latency_steps"] and 0 <= drawn["latency_steps"] <= 4
        assert env.config.actuator_tau == (drawn["actuator_tau"],) * 2
    venv.close()
    seen = []
    original = scenario_env.sample_scenarios

    def spy(*args, **kwargs):
        seen.append(kwargs.get("gap"))
        return original(*args, **kwargs)

    monkeypatch.setattr(scenario_env, "sample_scenarios", spy)
    gap = parse_gap(["latency_steps=0:2", "slip_std=0:0.05"])
    main(tiny_args(tmp_path / "run", total_timesteps=128, gap=gap))
    assert seen and all(g == {"latency_steps": (0, 2), "slip_std": (0, 0.05)} for g in seen)
    stored = json.loads((tmp_path / "run" / "train_args.json").read_text())["args"]
    assert stored["gap"] == {"latency_steps": [0, 2], "slip_std": [0, 0.05]}
