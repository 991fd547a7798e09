"""vfl train's user-set training distribution (--maneuvers, --maneuver-weights), --set KEY=VALUE and
the held-out score it prints at the end."""

import json

import pytest

import agents.training.build
import agents.training.train
from agents.training.train import TrainArgs, main, make_train_env


@pytest.fixture(name="user_module")
def user_module_fixture(user_folder, monkeypatch):
    """``usermaneuvers:zigzag`` importable (the user's folder on sys.path)."""
    monkeypatch.syspath_prepend(str(user_folder))
    return "usermaneuvers:zigzag"


def _leaders(venv) -> list:
    return [env.config.maneuver for env in venv.envs]


def test_the_training_mix_reaches_every_scenario_and_resumes(tmp_path, tiny_args, user_module, monkeypatch,
                                                             interrupt_training):
    """random, circle and a user's module:function by weight; train_args.json keeps the specs, and a run
    interrupted after a checkpoint resumes to exactly the uninterrupted parameters."""
    import torch

    import agents.training.scenario_env as scenario_env
    from agents.benchmark.distribution import check_training
    from agents.policies.sb3 import SB3Policy

    seen = []

    def guard(config):
        check_training(config)
        seen.append(config["maneuver"])

    monkeypatch.setattr(scenario_env, "check_training", guard)
    import yaml

    table = yaml.safe_load(agents.training.train.default_hyperparams_path("ppo").read_text())
    table["vfl_train"]["vfl_env/FollowTheLeader-v1"]["scenarios"] = {"envs_per_group": 1, "redraw_every": 1}
    hyperparams = tmp_path / "ppo.yml"
    hyperparams.write_text(yaml.safe_dump(table))
    mix = dict(maneuvers=("random", "circle", user_module), maneuver_weights=(1.0, 1.0, 2.0),
               hyperparams=str(hyperparams), n_envs=2, total_timesteps=768, checkpoint_freq=256,
               overrides={"n_steps": 64, "batch_size": 64, "n_epochs": 1})
    whole = main(tiny_args(tmp_path / "whole", **mix))
    assert len(seen) == 2 * (1 + 768 // 128)  # 2 groups, re-drawn after every rollout
    kinds = [m if isinstance(m, str) else getattr(m, "__name__", type(m).__name__) for m in seen]
    assert set(kinds) == {"RandomManeuver", "circle", "zigzag"}
    stored = json.loads((tmp_path / "whole" / "train_args.json").read_text())["args"]
    assert stored["maneuvers"] == ["random", "circle", user_module]
    assert stored["maneuver_weights"] == [1.0, 1.0, 2.0]

    with monkeypatch.context() as patch:
        interrupt_training(patch, 300)
        with pytest.raises(KeyboardInterrupt):
            main(tiny_args(tmp_path / "cut", **mix))
    resumed = main(TrainArgs(resume=str(tmp_path / "cut"), progress_bar=False))
    a = SB3Policy.load(whole["model"]).model.policy.state_dict()
    b = SB3Policy.load(resumed["model"]).model.policy.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_the_default_distribution_is_the_random_leader_alone(tmp_path, tiny_args):
    from agents.benchmark.distribution import sample_scenarios
    from agents.training.train import load_hyperparams

    hp = load_hyperparams("ppo")
    venv = make_train_env(tiny_args(tmp_path, n_envs=8), 8, hp)
    assert venv.scenarios == sample_scenarios(2, seed=0)  # 8 envs in groups of 4: draw 0 of seed 0
    venv.close()


def test_formation_training_groups_take_their_leaders_from_the_mix(tmp_path, tiny_args, user_module):
    """Without a scenarios block a formation trains on one scenario per copy (before 0.3.0: the eight
    TRAIN_GROUPS, every link at the paper's slot, which is held out)."""
    from agents.benchmark.distribution import is_held_out_slot, sample_scenarios
    from agents.training.scenario_env import draw_seed

    default = make_train_env(tiny_args(tmp_path, env="formation", n_followers=2), 8)
    assert _leaders(default) == [s.maneuver for s in sample_scenarios(8, seed=draw_seed(0, 0))]
    assert not any(is_held_out_slot(env.config.desired) for env in default.envs)
    circle = make_train_env(tiny_args(tmp_path, env="formation", n_followers=2, maneuvers=("circle",)), 8)
    assert {type(m).__name__ for m in _leaders(circle)} == {"Circle"}
    mixed = make_train_env(tiny_args(tmp_path, env="formation", n_followers=2,
                                     maneuvers=("random", user_module), maneuver_weights=(1.0, 3.0)), 8)
    kinds = [type(m).__name__ for m in _leaders(mixed)]
    assert set(kinds) == {"RandomManeuver", "FunctionManeuver"}  # some random leaders, the rest zigzag
    summary = main(tiny_args(tmp_path / "run", env="formation", n_followers=2, total_timesteps=256,
                             maneuvers=("random", user_module)))
    assert summary["env"] == "formation"
    for venv in (default, circle, mixed):
        venv.close()


@pytest.mark.parametrize("argv, message", [
    (["--maneuvers", "random", "figure_eight"], "maneuver 'figure_eight' is held out: training and tuning "
                                                "may not use it"),
    (["--maneuvers", "random", "circle", "--maneuver-weights", "1"],
     r"maneuver weights must be one per maneuver \(2\), got 1"),
    (["--maneuvers", "random", "circle", "--maneuver-weights", "1", "-1"],
     "maneuver weights must be positive finite numbers, got -1"),
    (["--maneuvers", "random", "nosuchmodule:fn"],
     "maneuver spec 'nosuchmodule:fn': no module 'nosuchmodule'"),
    (["--set", "gamma"], "--set takes KEY=VALUE .*'gamma'"),
    (["--set", "gamma=0.9", "--set", "gamma=0.8"], "--set gives 'gamma' twice"),
    (["--eval-seeds", "-1"], "eval_seeds must be an integer >= 0"),
])
def test_cli_refuses_bad_options_in_one_line_before_any_work(tmp_path, argv, message):
    from agents.cli import main as cli

    run = tmp_path / "run"
    with pytest.raises(SystemExit, match=f"^vfl train: {message}") as info:
        cli(["train", "--total-timesteps", "64", "--n-envs", "1", "--no-progress", "--save-dir", str(run),
             *argv])
    assert "\n" not in str(info.value) and not run.exists()


def test_cli_set_takes_repeated_key_value_and_the_old_json_object(monkeypatch, tmp_path):
    """Both backends get the same dict from --set."""
    from agents.cli import main as cli

    got = {}

    def fake_main(args):
        got["sb3"] = args.overrides
        return {"model": "m"}

    monkeypatch.setattr(agents.training.train, "main", fake_main)
    cli(["train", "--set", "learning_rate=0.001", "--set", "n_steps=64", "--set", '{"gamma": 0.9}',
         "--set", "policy_kwargs={'net_arch': [8]}", "--save-dir", str(tmp_path / "a")])
    assert got["sb3"] == {"learning_rate": 0.001, "n_steps": 64, "gamma": 0.9,
                          "policy_kwargs": {"net_arch": [8]}}
    from agents.training.rllib import cli as rllib_cli

    def fake_rllib(args, overrides):
        got["rllib"] = overrides
        return 0

    monkeypatch.setattr(rllib_cli, "run", fake_rllib)
    cli(["train", "--backend", "rllib", "--set", "lr=1e-4", "--set", '{"num_epochs": 2}'])
    assert got["rllib"] == {"lr": 1e-4, "num_epochs": 2}


def test_an_sb3_only_flag_with_the_rllib_backend_is_refused_before_ray_starts(monkeypatch):
    """--maneuvers, --algo, --hyperparams, --env, ... are read by the SB3 backend only: with --backend
    rllib they used to be ignored without a word."""
    from agents.cli import main as cli
    from agents.training.rllib import cli as rllib_cli

    monkeypatch.setattr(rllib_cli, "run", lambda args, overrides: pytest.fail("the run started"))
    with pytest.raises(SystemExit, match=r"--maneuvers is a flag of the SB3 backend: --backend rllib does "
                                         r"not read it \(it reads --address, "):
        cli(["train", "--backend", "rllib", "--maneuvers", "circle", "--iterations", "1"])
    with pytest.raises(SystemExit, match="--algo, --env, --hyperparams are flags of the SB3 backend"):
        cli(["train", "--backend", "rllib", "--algo", "sac", "--env", "formation", "--hyperparams", "x.yml"])
    # the flags it reads pass (here to a stand-in for the run)
    monkeypatch.setattr(rllib_cli, "run", lambda args, overrides: 0)
    assert cli(["train", "--backend", "rllib", "--seed", "3", "--n-followers", "2", "--iterations", "1",
                "--copies", "2", "--eval-seeds", "0", "--no-progress-bar"]) == 0


def test_the_held_out_score_is_printed_and_in_the_summary(tmp_path, capsys):
    """Model and observer-tuned on the held-out maneuvers x slots, as vfl evaluate scores them."""
    from agents.benchmark.distribution import HELD_OUT_MANEUVERS, HELD_OUT_SLOTS
    from agents.benchmark.harness import run
    from agents.cli import main as cli

    save = tmp_path / "run"
    cli(["train", "--total-timesteps", "128", "--n-envs", "2", "--no-progress", "--save-dir", str(save),
         "--set", "n_steps=64", "--set", "batch_size=64", "--eval-seeds", "2", "--eval-max-steps", "15",
         "--json", str(tmp_path / "summary.json")])
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert lines[-3].startswith("held-out score: mean image-plane RMS (lower is better) over 16 scenarios "
                                "(4 maneuvers x 4 slots), 2 seeds")
    assert lines[-2].startswith("  at 0 px: ") and lines[-1].startswith("  at 1 px: ")
    assert "model " in lines[-2] and "observer-tuned " in lines[-2]
    summary = json.loads((tmp_path / "summary.json").read_text())
    held = summary["held_out"]
    assert held == json.loads((save / "train_args.json").read_text())["summary"]["held_out"]
    assert (save / "held_out.json").is_file() and held["baseline"] == "observer-tuned"
    scores = {(r["policy"], r["noise_std"]): r["rms"] for r in held["scores"]}
    assert set(scores) == {(p, n) for p in ("model", "observer-tuned") for n in (0.0, 1.0)}
    direct = run([f"sb3:{save}", "observer-tuned"], HELD_OUT_MANEUVERS, seeds=[0, 1], noise_levels=[0.0, 1.0],
                 slots=HELD_OUT_SLOTS, max_steps=15, progress=False)
    for row in direct.ranking():
        name = "model" if row["policy"].startswith("sb3:") else row["policy"]
        assert scores[(name, row["noise_std"])] == pytest.approx(row["rms"], rel=1e-12)
        assert f"{name} {row['rms']:.4f}" in out


def test_no_held_out_score_with_zero_seeds(tmp_path, tiny_args):
    summary = main(tiny_args(tmp_path, total_timesteps=128, eval_seeds=0))
    assert "held_out" not in summary and not (tmp_path / "held_out.json").exists()
    with pytest.raises(ValueError, match="eval_noise must be a non-empty list"):
        main(tiny_args(tmp_path / "b", eval_noise=()))
    with pytest.raises(ValueError, match="eval_max_steps must be None or an integer >= 1"):
        main(tiny_args(tmp_path / "b", eval_max_steps=0))


def test_a_wedge_trains_on_a_v_of_training_slots_not_on_one_spot(tmp_path, tiny_args):
    """Every follower of a wedge follows the leader: one slot for all of them would put them on one spot
    (the env repeats a single pair); the slot is spread as the benchmark spreads it, and a draw whose
    mirrored arm comes near a held-out slot is skipped."""
    import numpy as np

    from agents.benchmark.distribution import is_held_out_slot, sample_scenarios
    from agents.benchmark.harness import scenario_slots
    from agents.training.build import formation_configs
    from agents.training.scenario_env import draw_seed

    venv = make_train_env(tiny_args(tmp_path, env="formation", n_followers=3, formation="wedge"), 8)
    for env in venv.envs:
        slots = np.asarray(env.config.slots)
        assert len({tuple(row) for row in slots}) == 3 and not is_held_out_slot(slots)
    venv.close()
    configs = formation_configs(64, 5, n_followers=3, formation="wedge")
    draws = sample_scenarios(4 * 64 + 16, seed=5)
    kept = [d for d in draws if not is_held_out_slot(scenario_slots({"n_followers": 3, "formation": "wedge"},
                                                                    d.desired))][:64]
    assert [c["maneuver"] for c in configs] == [d.maneuver for d in kept]
    assert kept != draws[:64]  # with this seed some draws' mirrored arms are skipped
    # a chain takes the first draws, as before
    chain = formation_configs(8, draw_seed(0, 0), n_followers=3, formation="chain")
    assert [c["desired"] for c in chain] == [d.desired for d in sample_scenarios(8, seed=draw_seed(0, 0))]


def test_formation_training_with_a_scenarios_block_draws_the_training_distribution(tmp_path, tiny_args):
    """ppo.yml's formation entry: one copy per scenario of the single follower's distribution (draw 0 of
    the seed), every link at its scenario's slot, none of them held out."""
    import numpy as np

    from agents.benchmark.distribution import is_held_out_slot, sample_scenarios
    from agents.training.train import load_hyperparams

    hp = load_hyperparams("ppo", "formation")
    assert hp["scenarios"] == {"envs_per_group": 1} and hp["features"] == "slot_error"
    venv = make_train_env(tiny_args(tmp_path, env="formation", n_followers=3, seed=2), 4, hp)
    drawn = sample_scenarios(4, seed=2_000_000)
    assert [env.num_envs for env in venv.envs] == [1, 1, 1, 1]
    for env, scenario in zip(venv.envs, drawn):
        assert np.allclose(env.config.slots, np.broadcast_to(scenario.desired, (3, 2)))
        assert env.config.dt == scenario.dt and env.config.noise_std == scenario.noise_std
        assert not is_held_out_slot(env.config.slots)
    venv.close()
    with pytest.raises(ValueError, match="scenarios.redraw_every must be 0 with env='formation'"):
        make_train_env(tiny_args(tmp_path, env="formation"), 4, {**hp, "scenarios": {"redraw_every": 2}})


@pytest.mark.parametrize("how", ["overwrite", "resume"])
def test_a_run_folder_in_use_by_another_vfl_train_is_refused_before_any_work(tmp_path, tiny_args, how):
    from agents.common.lock import folder_lock

    run = tmp_path / "run"
    main(tiny_args(run))
    before = (run / "model.zip").read_bytes()
    args = tiny_args(run, overwrite=True) if how == "overwrite" else TrainArgs(resume=str(run))
    flag = "--save-dir" if how == "overwrite" else "--resume"
    with folder_lock(flag, run), pytest.raises(ValueError, match=rf"{flag} .*run.* is in use by another "
                                                                  r"vfl train \(PID \d+\)"):
        main(args)
    assert (run / "model.zip").read_bytes() == before


def test_a_new_run_folder_is_locked_while_it_trains_and_free_after(tmp_path, tiny_args, monkeypatch):
    from agents.common import lock

    run, seen = tmp_path / "new" / "run", []
    original = agents.training.train.remove_previous_run

    def probe(save):  # inside the run: a second writer is refused
        with pytest.raises(ValueError, match=r"--x .* is in use by another command \(PID"):
            with lock.folder_lock("--x", save):
                pass
        seen.append(save)
        return original(save)

    monkeypatch.setattr(agents.training.train, "remove_previous_run", probe)
    main(tiny_args(run, overwrite=True))
    assert seen == [run]
    with lock.folder_lock("--save-dir", run):  # free once the run is over
        pass
    assert not (run / lock.LOCK_NAME).exists()
    left = tmp_path / "left"  # a folder holding only the lock file of a killed run is empty
    left.mkdir()
    (left / lock.LOCK_NAME).write_text("12345\n")
    assert main(tiny_args(left))["model"].endswith("model.zip")
