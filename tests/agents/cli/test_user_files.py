"""A maneuver in a file of the user's own folder (``./my_maneuver.py:fn``, no PYTHONPATH) reaches every
command that takes a maneuver: vfl train (its training mix), vfl render and vfl evaluate."""

import json

import pytest

from agents.cli import main as vfl


@pytest.fixture(name="user_folder")
def user_folder_fixture(user_folder, monkeypatch):
    """The user's folder (holding my_maneuver.py) as the current folder, not on sys.path."""
    monkeypatch.chdir(user_folder)
    return user_folder


def test_train_takes_a_maneuver_from_a_file_in_the_current_folder(user_folder, tiny_args, monkeypatch):
    import agents.training.scenario_env as scenario_env
    from agents.benchmark.distribution import check_training
    from agents.training.train import main

    seen = []

    def guard(config):
        check_training(config)
        seen.append(getattr(config["maneuver"], "__name__", type(config["maneuver"]).__name__))

    monkeypatch.setattr(scenario_env, "check_training", guard)
    main(tiny_args(user_folder / "run", maneuvers=("./my_maneuver.py:zigzag",), maneuver_weights=(1.0,)))
    assert seen and set(seen) == {"zigzag"}
    stored = json.loads((user_folder / "run" / "train_args.json").read_text())["args"]
    assert stored["maneuvers"] == ["./my_maneuver.py:zigzag"]


def test_render_takes_a_maneuver_from_a_file_in_the_current_folder(user_folder):
    assert vfl(["render", "--maneuver", "./my_maneuver.py:zigzag", "--steps", "20", "--size", "200x160",
                "--out", "a.png", "--json", "a.json", "--no-progress"]) == 0
    summary = json.loads((user_folder / "a.json").read_text())
    assert summary["maneuver"] == "zigzag" and summary["steps"] == 20
    assert (user_folder / "a.png").stat().st_size > 0


def test_evaluate_takes_a_maneuver_from_a_file_in_the_current_folder(user_folder, capsys):
    assert vfl(["evaluate", "--policies", "observer", "--maneuvers", "zig=./my_maneuver.py:zigzag",
                "--slots", "1.5,1", "--seeds", "1", "--noise", "0", "--max-steps", "40",
                "--json", "r.json", "--no-progress"]) == 0
    records = json.loads((user_folder / "r.json").read_text())["records"]
    assert {r["maneuver"] for r in records} == {"zig"}
    assert "zig" in capsys.readouterr().out
