"""The provenance block of the result files: code, packages, policy files and their sha256, command,
date, machine."""

import datetime
import hashlib
import json

from agents.benchmark.harness import run
from agents.benchmark.sweep import run_sweeps
from agents.common import provenance


def test_collect_records_the_code_packages_command_and_machine():
    p = provenance.collect(argv=["/usr/bin/vfl", "evaluate", "--seeds", "1", "--note", "a b"])
    import numpy

    import vfl_env

    assert p["vfl_env"] == vfl_env.__version__
    assert p["packages"]["numpy"] == numpy.__version__ and "gymnasium" in p["packages"]
    assert p["command"] == "vfl evaluate --seeds 1 --note 'a b'"
    assert datetime.datetime.fromisoformat(p["date"]).utcoffset() == datetime.timedelta(0)
    assert p["machine"]["cpu_count"] >= 1 and p["python"].count(".") == 2
    if p["commit"] is not None:  # a git checkout
        assert len(p["commit"]) == 40 and isinstance(p["dirty"], bool)
    json.dumps(p)


def test_policy_files_are_hashed(tmp_path):
    follower = tmp_path / "my_follower.py"
    follower.write_text("def make(env):\n    return None\n")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "model.zip").write_bytes(b"zip")
    (run_dir / "vecnormalize.pkl").write_bytes(b"norm")
    p = provenance.collect([f"mine={follower}:make", f"ppo=sb3:{run_dir}", "pretrained", "observer-tuned",
                            "observer", ("obj", object())])
    by_name = {e["name"]: e for e in p["policies"]}
    assert by_name["mine"]["spec"] == f"{follower}:make"
    assert by_name["mine"]["files"] == [{"path": str(follower),
                                         "sha256": hashlib.sha256(follower.read_bytes()).hexdigest()}]
    assert [f["sha256"] for f in by_name["ppo"]["files"]] == [hashlib.sha256(b"zip").hexdigest(),
                                                              hashlib.sha256(b"norm").hexdigest()]
    shipped = [f["path"].rsplit("/", 1)[1] for f in by_name["pretrained"]["files"]]
    assert shipped[:2] == ["model.zip", "vecnormalize.pkl"]
    tuned = [f["path"].rsplit("/", 1)[1] for f in by_name["observer-tuned"]["files"]]
    assert tuned == ["observer-tuned.json"]
    assert by_name["observer"]["files"] == [] and by_name["obj"]["spec"] is None


def test_a_model_zip_with_its_normaliser_beside_it(tmp_path):
    (tmp_path / "best.zip").write_bytes(b"m")
    (tmp_path / "best_vecnormalize.pkl").write_bytes(b"n")
    names = [p.name for p in provenance.spec_paths(f"sb3:{tmp_path / 'best'}")]
    assert names == ["best.zip", "best_vecnormalize.pkl"]


def test_benchmark_and_sweep_json_carry_provenance_and_keep_their_keys(tmp_path):
    bench = run(["observer"], ["paper"], seeds=[0], noise_levels=[0.0], slots=[(1.5, 1.0)], max_steps=10,
                progress=False)
    data = bench.to_dict()
    assert list(data)[:-1] == ["n_followers", "formation", "settings", "ranking", "summary", "rms_by_slot",
                               "rms_by_maneuver", "records"]
    assert data["provenance"]["policies"] == [] and data["provenance"]["vfl_env"]
    bench.provenance = provenance.collect(["observer"])
    bench.write_json(tmp_path / "r.json")
    stored = json.loads((tmp_path / "r.json").read_text())
    assert stored["provenance"]["policies"] == [{"name": "observer", "spec": "observer", "files": []}]
    result = run_sweeps(["observer"], ["paper"], [0], [0.0], ["latency_steps=0,1"],
                        slots=[(1.5, 1.0)], max_steps=10, progress=False)
    result.write_json(tmp_path / "s.json")
    stored = json.loads((tmp_path / "s.json").read_text())
    assert {"settings", "sweeps", "breaking_points", "records"} < set(stored)
    assert stored["provenance"]["packages"]["numpy"]
