"""The shipping rule: per algorithm the median training seed by validation score; pretrained the best."""

import json

import pytest

from agents.tools.ship import median_run, ship_algo, ship_pretrained


def _run(root, name, score, algo="ppo", lost=2):
    run = root / name
    run.mkdir(parents=True)
    (run / "validation.csv").write_text(
        "env_steps,rms_noise0,rms_noise1,lost,score,best\n"
        f"1000,9,9,30,9.0,1\n2000,{score},{score},{lost},{score},0\n")
    (run / "model.zip").write_bytes(name.encode())
    (run / "vecnormalize.pkl").write_bytes(b"n" + name.encode())
    (run / "train_args.json").write_text(json.dumps({"args": {"algo": algo}}))
    return run


def test_the_median_by_the_last_validation_row(tmp_path):
    runs = [_run(tmp_path, f"s{i}", score) for i, score in enumerate([0.09, 0.05, 0.07, 0.2, 0.06])]
    chosen, scored = median_run(runs)
    assert chosen["run"] == str(runs[0].parent / "s2")
    assert chosen["score"] == 0.07  # 0.05 0.06 [0.07] 0.09 0.2
    assert [c["score"] for c in scored] == [0.05, 0.06, 0.07, 0.09, 0.2]
    assert median_run(runs[:2])[0]["score"] == 0.09  # even count: the worse of the two middle ones


def test_ship_copies_the_median_and_records_the_rule(tmp_path):
    runs = [_run(tmp_path / "runs", f"s{i}", score) for i, score in enumerate([0.3, 0.1, 0.2])]
    dest = tmp_path / "pretrained" / "ppo"
    record = ship_algo("ppo", runs, dest=dest, command="test")
    assert (dest / "model.zip").read_bytes() == b"s2"
    stored = json.loads((dest / "SHIPPED.json").read_text())
    assert stored["chosen"]["score"] == 0.2 and len(stored["candidates"]) == 3 and "median" in stored["rule"]
    assert set(record["files"]) == {"model.zip", "vecnormalize.pkl", "train_args.json", "validation.csv"}
    with pytest.raises(ValueError, match=r"already holds \[.model.zip.*\]; pass --overwrite"):
        ship_algo("ppo", runs, dest=dest)
    assert (dest / "model.zip").read_bytes() == b"s2"


def test_a_run_of_another_algorithm_is_refused(tmp_path):
    runs = [_run(tmp_path, "a", 0.1), _run(tmp_path, "b", 0.2, algo="sac")]
    with pytest.raises(ValueError, match="trained with --algo sac, not ppo"):
        ship_algo("ppo", runs, dest=tmp_path / "d")
    assert not (tmp_path / "d").exists()


def test_pretrained_is_the_best_shipped_algorithm(tmp_path):
    root = tmp_path / "pretrained"
    for algo, score in (("ppo", 0.06), ("sac", 0.05), ("td3", 0.09)):
        ship_algo(algo, [_run(tmp_path / "runs", algo, score, algo=algo)], dest=root / algo)
    (root / "model.zip").write_bytes(b"old")
    with pytest.raises(ValueError, match="--overwrite"):
        ship_pretrained(root)
    record = ship_pretrained(root, overwrite=True)
    assert record["chosen"]["spec"] == "pretrained-sac" and (root / "model.zip").read_bytes() == b"sac"
    assert [c["spec"] for c in record["candidates"]] == ["pretrained-sac", "pretrained-ppo", "pretrained-td3"]


def test_no_validation_file_is_refused(tmp_path):
    (tmp_path / "r").mkdir()
    with pytest.raises(ValueError, match="no validation.csv"):
        median_run([tmp_path / "r"])


def test_the_card_lists_each_shipped_follower_with_its_retrain_command(tmp_path):
    from agents.tools.ship import card

    root = tmp_path / "pretrained"
    run = _run(tmp_path / "runs", "ppo-s3", 0.06)
    (run / "train_args.json").write_text(json.dumps({"args": {
        "algo": "ppo", "seed": 3, "total_timesteps": None, "overrides": {"learning_rate": "lin_3e-4"},
        "val_freq": 1000}, "summary": {"wall_time_s": 12.5}}))
    ship_algo("ppo", [run], dest=root / "ppo")
    ship_pretrained(root)
    lines = card(root).splitlines()
    assert len(lines) == 4 and lines[2].startswith("| `pretrained` | PPO | pretrained-ppo (ppo-s3) | 2,000 |")
    command = ("`vfl train --algo ppo --seed 3 --set learning_rate=lin_3e-4 --val-freq 1000 "
               "--save-dir runs/NAME`")
    assert f"{command} | 12.5 |" in lines[3]


def test_the_validation_table_gives_each_sets_median_best_and_worst(tmp_path, monkeypatch):
    from agents.tools.ship import validation_table

    for i, score in enumerate([0.3, 0.1, 0.2]):
        _run(tmp_path / "runs", f"a-seed{i}", score, lost=i)
    text = validation_table([f"a={tmp_path}/runs/a-seed*"])
    assert "| a | 3 | a-seed2 | 0.2000 | 0.1000 | 0.3000 | 1, 2, 0 |" in text
    with pytest.raises(ValueError, match="no run matches"):
        validation_table([f"b={tmp_path}/none*"])
    with pytest.raises(ValueError, match="NAME=GLOB"):
        validation_table(["nolabel"])


def test_runs_of_two_recipes_are_not_one_median(tmp_path):
    a, b = _run(tmp_path, "a", 0.1), _run(tmp_path, "b", 0.2)
    (b / "train_args.json").write_text(json.dumps({"args": {"algo": "ppo", "overrides": {"gamma": 0.9}}}))
    with pytest.raises(ValueError, match=r"run '.*b' does not belong with '.*a': overrides"):
        ship_algo("ppo", [a, b], dest=tmp_path / "d")
    (b / "train_args.json").write_text("{broken")
    with pytest.raises(ValueError, match="has no readable train_args.json"):
        ship_algo("ppo", [a, b], dest=tmp_path / "d")
    assert not (tmp_path / "d").exists()


def test_a_failed_copy_leaves_the_shipped_set_as_it_was(tmp_path, monkeypatch):
    import agents.tools.ship as ship

    dest = tmp_path / "pretrained" / "ppo"
    ship_algo("ppo", [_run(tmp_path / "r1", "old", 0.1)], dest=dest)
    real = ship.shutil.copyfile

    def fail_on_normaliser(src, dst):
        if str(src).endswith("vecnormalize.pkl"):
            raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(ship.shutil, "copyfile", fail_on_normaliser)
    with pytest.raises(OSError, match="disk full"):
        ship_algo("ppo", [_run(tmp_path / "r2", "new", 0.1)], dest=dest, overwrite=True)
    assert (dest / "model.zip").read_bytes() == b"old" and (dest / "vecnormalize.pkl").read_bytes() == b"nold"
    assert sorted(p.name for p in dest.iterdir()) == ["SHIPPED.json", "model.zip", "train_args.json",
                                                       "validation.csv", "vecnormalize.pkl"]


def test_the_formation_follower_ships_from_formation_runs_only_and_is_no_candidate_of_pretrained(tmp_path):
    from agents.tools.ship import card

    root = tmp_path / "pretrained"
    runs = []
    for i, score in enumerate([0.05, 0.04, 0.06]):
        run = _run(tmp_path / "runs", f"form-s{i}", score)
        (run / "train_args.json").write_text(json.dumps({"args": {"algo": "ppo", "env": "formation",
                                                                  "seed": i, "n_followers": 3}}))
        runs.append(run)
    with pytest.raises(ValueError, match=r"--env single, not formation \(pretrained-formation\)"):
        ship_algo("formation", runs + [_run(tmp_path / "runs", "single", 0.01)], dest=root / "formation")
    with pytest.raises(ValueError, match=r"trained with --env formation, not single \(pretrained-ppo\)"):
        ship_algo("ppo", runs, dest=root / "ppo")
    record = ship_algo("formation", runs, dest=root / "formation")
    assert record["spec"] == "pretrained-formation" and record["chosen"]["score"] == 0.05
    single = _run(tmp_path / "runs", "ppo", 0.07)
    (single / "train_args.json").write_text(json.dumps({"args": {"algo": "ppo", "seed": 0}}))
    ship_algo("ppo", [single], dest=root / "ppo")
    assert ship_pretrained(root)["chosen"]["spec"] == "pretrained-ppo"  # 0.05 < 0.07, but not a candidate
    row = [line for line in card(root).splitlines() if line.startswith("| `pretrained-formation`")]
    assert row and "PPO (formation, 3 followers)" in row[0] and "--env formation" in row[0]
