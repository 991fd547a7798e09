"""vfl search: an Optuna study over vfl train runs, scored on the training-side validation set only."""

from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("optuna")
pytest.importorskip("stable_baselines3")

from agents.benchmark import distribution  # noqa: E402
from agents.training import scenario_env, validation  # noqa: E402
from agents.training.search import SPACES, SearchArgs, best_file_text, main, objective_of  # noqa: E402
from agents.training.zoo import load_hyperparams  # noqa: E402


def _tiny(out, trials=2, **kw) -> SearchArgs:
    return SearchArgs(algo="ppo", trials=trials, steps=256, seed=3, startup=1, out=str(out), n_envs=4,
                      val_episodes=2, **kw)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A two-trial study, with every training and validation config it built recorded."""
    seen = []
    original = distribution.check_training

    def record(config):
        seen.append(dict(config))
        return original(config)

    mp = pytest.MonkeyPatch()
    mp.setattr(scenario_env, "check_training", record)
    mp.setattr(validation, "check_training", record)
    out = tmp_path_factory.mktemp("search") / "study"
    try:
        summary = main(_tiny(out), command="vfl search (test)")
    finally:
        mp.undo()
    return out, summary, seen


def test_a_study_writes_its_trials_the_best_file_and_the_budget(study):
    out, summary, _ = study
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [r["state"] for r in rows] == ["COMPLETE", "COMPLETE"]
    assert summary["budget_env_steps"] == 2 * 256 and summary["trials_done"] == 2
    best = summary["best"]
    assert best["objective"] == min(float(r["objective"]) for r in rows)
    value, score, lost = objective_of(out / "trials" / f"{best['number']:03d}" / "validation.csv")
    assert value == best["objective"] == score and lost == best["lost"]
    stored = json.loads((out / "search.json").read_text())
    assert stored["best"]["settings"] == best["settings"] and "provenance" in stored
    hp = load_hyperparams("ppo", "single", out / "best.yml")  # vfl train --hyperparams reads it
    for key, v in best["settings"].items():
        assert hp[key] == v
    assert hp["n_timesteps"] == 256  # the trials' budget
    assert hp["scenarios"] == load_hyperparams("ppo", "single")["scenarios"]  # the vfl_train block kept


def test_a_search_never_builds_a_held_out_maneuver_or_slot(study):
    _, _, seen = study
    assert len(seen) > 4  # training groups and validation scenarios of both trials
    for config in seen:
        m = config.get("maneuver")
        assert not (isinstance(m, str) and m in distribution.HELD_OUT_MANEUVERS), config
        assert not distribution.is_held_out_slot(config["desired"]), config


def test_the_same_command_resumes_and_other_settings_are_refused(study, tmp_path):
    out, summary, _ = study
    again = main(_tiny(out), command="again")  # nothing missing: no trial runs
    assert again["trials_done"] == 2 and again["best"] == summary["best"]
    with pytest.raises(ValueError, match=r"other settings.*steps"):
        main(SearchArgs(**{**_tiny(out).__dict__, "steps": 512}))
    with pytest.raises(ValueError, match=r"holds a study of another algorithm \(vfl-ppo\)"):
        main(SearchArgs(**{**_tiny(out).__dict__, "algo": "sac"}))


def test_a_resumed_study_draws_new_settings(tmp_path):
    out = tmp_path / "resumed"
    random = {"startup": 4}  # both trials from the random start-up draws, where a re-seeded sampler repeats
    main(SearchArgs(**{**_tiny(out, trials=1).__dict__, **random}), command="first")
    after = main(SearchArgs(**{**_tiny(out, trials=2).__dict__, **random}), command="resumed")
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert after["trials_done"] == 2 and rows[0]["settings"] != rows[1]["settings"]


@pytest.mark.parametrize("field,value,match", [
    ("algo", "a2c", "algo must be one of"), ("trials", 0, "trials must be an integer >= 1"),
    ("steps", 1.5, "steps must be"), ("seed", -1, "seed must be"), ("n_envs", 0, "n_envs must be"),
])
def test_bad_settings_are_refused_before_any_work(tmp_path, field, value, match):
    out = tmp_path / "s"
    with pytest.raises(ValueError, match=match):
        main(SearchArgs(**{**_tiny(out).__dict__, field: value}))
    assert not out.exists()


def test_a_non_empty_folder_without_a_study_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="exists, is not empty and holds no study"):
        main(_tiny(tmp_path))
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("algo", sorted(SPACES))
def test_every_space_gives_settings_the_trainer_accepts(algo):
    import optuna

    settings = SPACES[algo](optuna.trial.FixedTrial({
        "learning_rate": 3e-4, "lr_schedule": "linear", "n_steps": 128, "batch_size": 512, "n_epochs": 10,
        "gamma": 0.98, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0, "precision_weight": 1.0,
        "tau": 0.01, "action_noise_std": 0.1}))
    text = best_file_text(algo, settings, "test")
    assert text.startswith("# test\n")
    from agents.training.build import algo_kwargs

    kwargs = algo_kwargs({k: v for k, v in settings.items() if k != "precision_weight"}, algo)
    assert kwargs["gamma"] == 0.98


@pytest.mark.parametrize("algo", sorted(SPACES))
def test_a_best_file_trains_the_trial_settings_and_its_entry_is_the_zoos(algo, tmp_path):
    """vfl train --hyperparams best.yml trains what the trial trained (TD3's noise too: it once kept the
    file's noise_std beside the trial's action_noise_std, and the file's won); the entry holds only the
    zoo's keys and the algorithm's (what only vfl train builds is in the vfl_train block)."""
    import optuna
    import yaml

    settings = SPACES[algo](optuna.trial.FixedTrial({
        "learning_rate": 3e-4, "lr_schedule": "linear", "n_steps": 128, "batch_size": 512, "n_epochs": 10,
        "gamma": 0.98, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0, "precision_weight": 1.0,
        "tau": 0.01, "action_noise_std": 0.05}))
    path = tmp_path / "best.yml"
    path.write_text(best_file_text(algo, settings, "test", 256))
    hp = load_hyperparams(algo, "single", path)
    for key, value in settings.items():
        assert hp[key] == value, key
    import inspect

    from agents.training.build import _algo_class

    entry = yaml.safe_load(path.read_text())["vfl_env/FollowTheLeader-v1"]
    zoo_keys = {"n_timesteps", "policy", "n_envs", "normalize", "env_wrapper", "vec_env_wrapper",
                "policy_kwargs", "noise_type", "noise_std"}  # what RL Zoo takes itself; the rest it passes on
    assert set(entry) - zoo_keys <= set(inspect.signature(_algo_class(algo).__init__).parameters)
    if algo == "td3":
        assert (entry["noise_type"], entry["noise_std"]) == ("normal", 0.05)


def test_an_entry_with_two_values_of_the_exploration_noise_is_refused():
    from agents.training.zoo import read_entry

    with pytest.raises(ValueError, match=r"noise_std \(0.1\) and action_noise_std \(0.05\) are one setting"):
        read_entry({"noise_type": "normal", "noise_std": 0.1, "action_noise_std": 0.05})
    with pytest.raises(ValueError, match="noise_type: normal needs noise_std"):
        read_entry({"noise_type": "normal"})
    with pytest.raises(ValueError, match=r"knows 'normal' \(with noise_std\), got None"):
        read_entry({"noise_std": 0.1})
    with pytest.raises(ValueError, match=r"\['action_noise_std'\] are given both in the entry and in its"):
        read_entry({"noise_type": "normal", "noise_std": 0.1}, {"action_noise_std": 0.05})


def test_report_tables_the_trials_best_first(study, capsys):
    from agents.cli import main as vfl
    from agents.training.search import report

    out, summary, _ = study
    text = report(out)
    assert "2 trials of 256 env steps each (PPO" in text
    first = text.splitlines()[4]
    assert first.startswith(f"| {summary['best']['number']} | {summary['best']['objective']:.4f} |")
    assert vfl(["search", "--report", str(out)]) == 0 and capsys.readouterr().out == text
    with pytest.raises(SystemExit, match="holds no study"):
        vfl(["search", "--report", str(out / "trials")])


def test_several_seeds_per_trial_score_their_mean(tmp_path):
    out = tmp_path / "multi"
    summary = main(_tiny(out, trials=1, seeds_per_trial=2), command="test")
    runs = sorted(p.name for p in (out / "trials" / "000").iterdir())
    assert runs == ["seed-3", "seed-4"] and summary["budget_env_steps"] == 2 * 256
    assert [p.rpartition("/")[2] for p in summary["best"]["runs"]] == runs
    scores = [objective_of(out / "trials" / "000" / r / "validation.csv")[1] for r in runs]
    assert summary["best"]["objective"] == pytest.approx(sum(scores) / 2)
    from agents.training.search import report

    assert "2 training seeds per trial (3..4)" in report(out)
    with pytest.raises(ValueError, match="other settings.*seeds_per_trial"):
        main(_tiny(out, trials=1))


def test_a_second_search_on_a_folder_in_use_is_refused_before_any_work(tmp_path):
    from agents.common.lock import folder_lock

    out = tmp_path / "study"
    out.mkdir()
    with folder_lock("--out", out), pytest.raises(ValueError, match=r"--out .*study.* is in use by another "
                                                                     r"vfl search \(PID \d+\)"):
        main(_tiny(out))
    assert not (out / "study.db").exists() and not (out / "trials").exists()


def test_a_folder_left_with_only_its_lock_is_not_refused_as_foreign(tmp_path):
    out = tmp_path / "study"
    out.mkdir()
    (out / ".vfl.lock").write_text("12345\n")  # a search killed before it made study.db
    summary = main(_tiny(out, trials=1))
    assert summary["trials_done"] == 1
