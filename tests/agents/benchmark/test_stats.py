"""Sets of training runs as one policy, and the rliable statistics over training seeds."""

import json
import shutil

import numpy as np
import pytest

rliable = pytest.importorskip("rliable", reason="the stats extra (rliable) is not installed")

from agents.benchmark import stats  # noqa: E402
from agents.cli import main as cli_main  # noqa: E402
from agents.policies.runsets import expand_runsets, is_runset, run_folders  # noqa: E402


def test_the_vectorised_probability_of_improvement_is_rliables():
    from rliable import metrics

    rng = np.random.default_rng(0)
    for m, n, tasks in ((5, 1, 16), (4, 3, 6), (1, 1, 3)):
        x, y = np.round(rng.normal(size=(m, tasks)), 1), np.round(rng.normal(size=(n, tasks)), 1)  # ties
        expected = metrics.probability_of_improvement(x, y)
        assert stats.probability_of_improvement(x, y) == pytest.approx(expected)


def _run(folder):
    folder.mkdir(parents=True)
    (folder / "model.zip").write_bytes(b"")
    return folder


def test_a_glob_is_a_set_of_runs_sorted_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("ppo-seed1", "ppo-seed0", "other"):
        _run(tmp_path / "runs" / name)
    (tmp_path / "runs" / "ppo-seed9").mkdir()  # no model: not a run
    (tmp_path / "runs" / "ppo-seed0" / "validation.csv").write_text("env_steps\n")
    assert is_runset("sb3:runs/ppo-*") and not is_runset("sb3:runs/ppo-seed0") and not is_runset("a*:b")
    items, groups = expand_runsets(["ppo=sb3:runs/ppo-seed*", "observer"])
    assert items == [("ppo/ppo-seed0", "sb3:runs/ppo-seed0"), ("ppo/ppo-seed1", "sb3:runs/ppo-seed1"),
                     "observer"]
    assert groups == {"ppo/ppo-seed0": "ppo", "ppo/ppo-seed1": "ppo", "observer": "observer"}
    assert run_folders(items) == {"ppo/ppo-seed0": "runs/ppo-seed0"}
    items, _ = expand_runsets(["ppo=sb3:runs/*/model.zip"])  # model files: named by their run
    assert [label for label, _ in items] == ["ppo/other", "ppo/ppo-seed0", "ppo/ppo-seed1"]


@pytest.mark.parametrize("spec, message", [
    ("ppo=sb3:runs/nothing*", "no run matches 'runs/nothing*'"),
    ("sb3:runs/*", "a set of runs needs a label, e.g. ppo=sb3:runs/*"),
])
def test_a_set_of_runs_is_refused_without_matches_or_label(tmp_path, monkeypatch, spec, message):
    monkeypatch.chdir(tmp_path)
    _run(tmp_path / "runs" / "a")
    with pytest.raises(ValueError, match=message.replace("*", r"\*").replace("(", r"\(")):
        expand_runsets([spec])


def _records(values: dict[str, np.ndarray], noise=0.0):
    """Records of policies on tasks x seeds from ``{label: (tasks, seeds) array}``."""
    out = []
    for label, a in values.items():
        for j in range(a.shape[0]):
            for k in range(a.shape[1]):
                out.append({"policy": label, "maneuver": f"m{j}", "slot": "(1, 1)", "noise_std": noise,
                            "seed": k, "follower": 0, "rms": float(a[j, k]), "success": True})
    return out


def test_group_statistics_have_known_answers():
    from scipy.stats import trim_mean

    rng = np.random.default_rng(1)
    runs = {f"ppo/s{i}": 0.05 + 0.01 * i + 0.002 * rng.random((8, 3)) for i in range(4)}
    base = {"observer": 0.2 + 0.002 * rng.random((8, 3))}
    records = _records(runs | base)
    groups = {label: "ppo" for label in runs} | {"observer": "observer"}
    rows = {r["policy"]: r for r in stats.group_stats(records, groups, [0.0])}
    ppo, obs = rows["ppo"], rows["observer"]
    means = np.array([a.mean(axis=1) for a in runs.values()])  # (runs, tasks)
    assert ppo["runs"] == 4 and ppo["tasks"] == 8 and ppo["eval_seeds"] == 3
    assert ppo["iqm"] == pytest.approx(trim_mean(means, 0.25, axis=None))
    assert ppo["mean"] == pytest.approx(means.mean())
    assert ppo["iqm_lo"] <= ppo["iqm"] <= ppo["iqm_hi"] and ppo["iqm_hi"] > ppo["iqm_lo"]
    assert ppo["sd_train"] == pytest.approx(np.std(means.mean(axis=1), ddof=1))
    assert ppo["sd_eval"] == pytest.approx(np.mean([np.std(a, axis=1, ddof=1) for a in runs.values()]))
    assert ppo["best_run"] == pytest.approx(means.mean(axis=1).min())
    assert ppo["reference"] == "observer" and ppo["p_better"] == 1.0  # every run beats it on every task
    assert obs["sd_train"] is None and obs["p_better"] is None and obs["iqm_lo"] == obs["iqm_hi"]
    text = stats.stats_markdown(list(rows.values()))
    assert text.index("| ppo |") < text.index("| observer |")  # best IQM first


def test_the_bootstrap_intervals_are_the_same_on_every_run_and_leave_numpys_rng_alone():
    """rliable's bootstraps draw from numpy's global RNG, not from the random_state they are given:
    the same records and seed give the same intervals whatever that RNG's state, and it is restored."""
    rng = np.random.default_rng(2)
    records = _records({f"ppo/s{i}": 0.05 + 0.02 * rng.random((6, 3)) for i in range(5)}
                       | {"observer": 0.04 + 0.02 * rng.random((6, 3))})
    groups = {f"ppo/s{i}": "ppo" for i in range(5)} | {"observer": "observer"}
    rows = []
    for state in (1, 2):
        np.random.seed(state)
        rows.append(stats.group_stats(records, groups, [0.0]))
        assert np.random.randint(1 << 30) == np.random.RandomState(state).randint(1 << 30)
    assert rows[0] == rows[1]
    assert stats.group_stats(records, groups, [0.0], seed=1) != rows[0]  # the seed is what sets them


def test_marl_eval_json_has_its_raw_data_form():
    records = _records({"ppo/a": np.full((2, 3), 0.1), "ppo/b": np.full((2, 3), 0.2),
                        "observer": np.full((2, 3), 0.3)})
    groups = {"ppo/a": "ppo", "ppo/b": "ppo", "observer": "observer"}
    curves = {"ppo/a": [{"env_steps": 10, "noise_std": 0.0, "episode": 0, "rms": 0.5, "lost": 0},
                        {"env_steps": 20, "noise_std": 0.0, "episode": 0, "rms": 0.4, "lost": 0}]}
    data = stats.marl_eval_json(records, groups, curves)
    task = data["vfl_env"]["m0@(1, 1)@0px"]
    assert set(task) == {"ppo", "observer"} and set(task["ppo"]) == {"run_0", "run_1"}
    assert task["ppo"]["run_1"]["absolute_metrics"] == {"rms": [0.2] * 3, "neg_rms": [-0.2] * 3}
    steps = data["vfl_env"]["validation@0px"]["ppo"]["run_0"]
    assert steps["step_1"] == {"step_count": 20, "rms": [0.4], "neg_rms": [-0.4]}


@pytest.mark.slow
def test_vfl_evaluate_reports_a_set_of_runs_over_training_seeds(tmp_path, capsys, monkeypatch, tiny_run):
    save, _ = tiny_run
    for name in ("seed0", "seed1"):
        shutil.copytree(save, tmp_path / "runs" / name)
    monkeypatch.chdir(tmp_path)
    code = cli_main(["evaluate", "--policies", "tiny=sb3:runs/seed*", "observer", "--maneuvers", "paper",
                     "weave", "--slots", "1.5,1", "--seeds", "2", "--noise", "0", "--max-steps", "40",
                     "--json", "r.json", "--out", "out", "--no-progress-bar"])
    assert code == 0
    out = capsys.readouterr().out
    assert "| tiny/seed0 |" in out and "| tiny/seed1 |" in out  # each run in the usual tables
    assert "Over training seeds (rliable)" in out and "| tiny | 0 | 2 |" in out
    policies = {r["policy"] for r in json.loads((tmp_path / "r.json").read_text())["records"]}
    assert policies == {"tiny/seed0", "tiny/seed1", "observer"}
    rows = json.loads((tmp_path / "out" / "stats.json").read_text())["rows"]
    assert {r["policy"]: r["runs"] for r in rows} == {"tiny": 2, "observer": 1}
    marl = json.loads((tmp_path / "out" / "marl_eval.json").read_text())["vfl_env"]
    assert set(marl) == {"paper@(1.5, 1)@0px", "weave@(1.5, 1)@0px"}
    assert (tmp_path / "out" / "profiles_noise0px.png").stat().st_size > 0


def test_a_foreign_run_in_a_set_is_refused_by_name(tmp_path, monkeypatch):
    import json

    monkeypatch.chdir(tmp_path)
    base = {"algo": "ppo", "env": "single", "sensing": "pose", "leader_velocity": "hidden",
            "n_followers": 3, "formation": "chain"}
    for name, change in (("ppo-seed0", {}), ("ppo-seed1", {}), ("sac-seed0", {"algo": "sac"})):
        run = _run(tmp_path / "runs" / name)
        (run / "train_args.json").write_text(json.dumps({"args": {**base, **change}}))
    items, _ = expand_runsets(["ppo=sb3:runs/ppo-seed*"])
    assert len(items) == 2
    with pytest.raises(ValueError, match=r"run 'runs/sac-seed0' does not belong with 'runs/ppo-seed0': "
                                         r"algo 'sac' \(not 'ppo'\)"):
        expand_runsets(["mixed=sb3:runs/*"])


def test_a_budget_given_by_flag_or_by_the_file_is_one_budget_once_trained(tmp_path, monkeypatch):
    import json

    monkeypatch.chdir(tmp_path)
    base = {"algo": "sac", "env": "single", "sensing": "pose", "leader_velocity": "hidden"}
    runs = {"sac-seed0": ({"total_timesteps": 606208}, {"total_timesteps": 606208}),
            "sac-seed1": ({"total_timesteps": None}, {"total_timesteps": 606208}),  # the file's 606208
            "sac-seed2": ({"total_timesteps": None}, None),  # still training: compared as given
            "long-seed0": ({"total_timesteps": None}, {"total_timesteps": 1001472})}
    for name, (args, summary) in runs.items():
        run = _run(tmp_path / "runs" / name)
        (run / "train_args.json").write_text(json.dumps({"args": {**base, **args}, "summary": summary}))
    items, _ = expand_runsets(["sac=sb3:runs/sac-seed[01]"])
    assert len(items) == 2
    with pytest.raises(ValueError, match=r"total_timesteps None \(not 606208\)"):
        expand_runsets(["sac=sb3:runs/sac-seed*"])
    with pytest.raises(ValueError, match=r"total_timesteps 606208 \(not 1001472\)"):
        expand_runsets(["mixed=sb3:runs/*-seed0"])


def test_group_colours_never_repeat_up_to_twenty_groups():
    from agents.benchmark.stats import group_colors

    for n in (3, 10, 14, 20):
        colors = group_colors([f"g{i}" for i in range(n)])
        assert len(set(colors.values())) == n
