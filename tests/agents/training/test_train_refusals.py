"""vfl train refuses, before any work: a --json that is one of the run's own files, a negative
--checkpoint-freq, a hyperparameter file that is not valid YAML (agents/cli/train.py,
agents/training/args.py)."""

import pytest

from agents.cli import main as cli


def _never(*_args, **_kwargs):
    raise AssertionError("the work started before the settings were checked")


@pytest.fixture(name="train")
def _train(tmp_path, monkeypatch):
    import agents.training.build

    monkeypatch.setattr(agents.training.build, "setup", _never)

    def run(*argv):
        return cli(["train", "--total-timesteps", "64", "--no-progress", "--save-dir", str(tmp_path / "run"),
                    *argv])

    return run


@pytest.mark.parametrize("name", ["model.zip", "vecnormalize.pkl", "train_args.json", "checkpoints/x.json",
                                  "best/model.zip", "logs/progress.csv"])
def test_json_may_not_be_one_of_the_runs_own_files(train, tmp_path, name):
    with pytest.raises(SystemExit, match=r"^vfl train: --json '.*' is one of the files the run writes in"):
        train("--json", str(tmp_path / "run" / name))
    assert not (tmp_path / "run").exists()


def test_json_next_to_the_runs_files_is_fine(tmp_path, monkeypatch):
    import agents.training.train

    monkeypatch.setattr(agents.training.train, "main", lambda args: {"model": "m"})
    cli(["train", "--no-progress", "--save-dir", str(tmp_path / "run"),
         "--json", str(tmp_path / "run" / "s.json")])
    assert (tmp_path / "run" / "s.json").read_text().startswith("{")


def test_json_may_not_be_the_hyperparameter_file(train, tmp_path):
    hp = tmp_path / "hp.yml"
    hp.write_text("{}\n")
    with pytest.raises(SystemExit, match=r"--json '.*hp.yml' is the --hyperparams file, which this run"):
        train("--hyperparams", str(hp), "--json", str(hp))
    assert hp.read_text() == "{}\n"


@pytest.mark.parametrize("flag", ["--checkpoint-freq", "--eval-freq"])
def test_negative_frequencies_are_refused(train, flag):
    name = flag[2:].replace("-", "_")
    with pytest.raises(SystemExit, match=f"^vfl train: {name} must be an integer >= 0, got -1$"):
        train(flag, "-1")


@pytest.mark.parametrize("text, message", [
    ("a: [1, 2\n", r"is not valid YAML at line 2, column 1: expected ',' or ']'"),
    ("- 1\n- 2\n", "must be a mapping of env ids to entries .*got a list"),
    (": : :\n", "is not valid YAML"),
])
def test_a_bad_hyperparameter_file_is_one_line(train, tmp_path, text, message):
    hp = tmp_path / "hp.yml"
    hp.write_text(text)
    with pytest.raises(SystemExit, match=f"^vfl train: hyperparams file '.*hp.yml' {message}") as info:
        train("--hyperparams", str(hp))
    assert "\n" not in str(info.value)
