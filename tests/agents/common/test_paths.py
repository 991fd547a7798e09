"""Output paths: every command refuses a bad one before any work; every write is atomic
(agents/common/paths.py)."""

import os

import pytest

from agents.cli import main as cli
from agents.common.paths import atomic_path, check_output_dir, check_output_file, save_figure, write_text


@pytest.fixture(name="bad")
def bad_paths(tmp_path):
    """A file, a path below that file, and a folder."""
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    folder = tmp_path / "folder"
    folder.mkdir()
    return {"file": a_file, "below_file": a_file / "out.json", "folder": folder}


def test_check_output_file(bad, tmp_path):
    assert check_output_file("--json", None) is None
    deep = tmp_path / "new" / "deeper" / "x.json"  # missing folders are made when writing
    assert check_output_file("--json", deep) == deep
    assert check_output_file("--json", bad["file"]) == bad["file"]  # an existing file is replaced
    with pytest.raises(ValueError, match=r"^--json '.*a_file/out.json': '.*a_file' is a file, not a folder$"):
        check_output_file("--json", bad["below_file"])
    with pytest.raises(ValueError, match=r"^--csv '.*folder' is a folder; give a file path$"):
        check_output_file("--csv", bad["folder"])
    with pytest.raises(ValueError, match="--csv must be a file path"):
        check_output_file("--csv", "")


def test_check_output_dir(bad, tmp_path):
    assert check_output_dir("--out", tmp_path / "new") == tmp_path / "new"
    assert check_output_dir("--out", bad["folder"], overwrite=False) == bad["folder"]  # empty: fine
    (bad["folder"] / "x").write_text("x")
    with pytest.raises(ValueError, match=r"--save-dir '.*folder' exists and is not empty; pass --overwrite"):
        check_output_dir("--save-dir", bad["folder"], overwrite=False)
    with pytest.raises(ValueError, match=r"^--out '.*a_file' is a file; give a folder$"):
        check_output_dir("--out", bad["file"])
    with pytest.raises(ValueError, match="is a file, not a folder"):
        check_output_dir("--out", bad["file"] / "sub")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_unwritable_folder_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(ValueError, match="is not writable"):
            check_output_file("--json", locked / "x.json")
        with pytest.raises(ValueError, match="is not writable"):
            check_output_dir("--out", locked / "run")
    finally:
        locked.chmod(0o700)


def test_atomic_path_keeps_the_old_file_when_the_write_fails(tmp_path):
    target = tmp_path / "table.csv"
    write_text(target, "old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".csv"
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]  # no temp file left
    write_text(target, "new\n")
    assert target.read_text() == "new\n" and sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_save_figure_is_atomic_and_a_valid_png(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [1, 0])
    path = save_figure(fig, tmp_path / "plot.png", dpi=50)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plot.png"]


def _never(*_args, **_kwargs):
    raise AssertionError("the work started before the output paths were checked")


@pytest.mark.parametrize("flag", ["--csv", "--summary-csv", "--json"])
def test_evaluate_refuses_bad_files_before_the_run(bad, flag, monkeypatch):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    for kind, msg in (("below_file", "is a file, not a folder"), ("folder", "is a folder; give a file path")):
        with pytest.raises(SystemExit, match=f"vfl evaluate: {flag} .*{msg}"):
            cli(["evaluate", "--policies", "fl-speed", flag, str(bad[kind])])
    with pytest.raises(SystemExit, match="vfl evaluate: --out .*a_file' is a file; give a folder"):
        cli(["evaluate", "--policies", "fl-speed", "--out", str(bad["file"])])


def test_render_refuses_bad_files_before_the_run(bad, monkeypatch):
    import agents.cli.render as render

    monkeypatch.setattr(render, "_Runner", _never)
    with pytest.raises(SystemExit, match="vfl render: error: --out '"):
        cli(["render", "--out", str(bad["folder"])])
    with pytest.raises(SystemExit, match="vfl render: error: --out .*is a file, not a folder"):
        cli(["render", "--out", str(bad["file"] / "a.gif")])
    with pytest.raises(SystemExit, match="vfl render: error: --json '"):
        cli(["render", "--out", str(bad["folder"] / "a.gif"), "--json", str(bad["folder"])])
    assert not (bad["folder"] / "a.gif").exists()


@pytest.mark.parametrize("flag", ["--json", "--table", "--plot"])
def test_bench_refuses_bad_files_before_the_run(bad, flag, monkeypatch):
    import agents.tools.bench

    monkeypatch.setattr(agents.tools.bench, "run_bench", _never)
    name = "out.png" if flag == "--plot" else "out.json"
    with pytest.raises(SystemExit, match=f"vfl bench: error: {flag} .*is a file, not a folder"):
        cli(["bench", flag, str(bad["file"] / name)])
    with pytest.raises(SystemExit, match=f"vfl bench: error: {flag} .*"):
        cli(["bench", flag, str(bad["folder"])])


def test_reproduce_refuses_bad_paths_before_the_run(bad, monkeypatch):
    import agents.paper.reproduce as reproduce

    monkeypatch.setattr(reproduce, "simulate", _never)
    with pytest.raises(SystemExit, match="vfl reproduce: --out .*a_file' is a file; give a folder"):
        cli(["reproduce", "--quick", "--out", str(bad["file"])])
    with pytest.raises(SystemExit, match="vfl reproduce: --json .*is a folder"):
        cli(["reproduce", "--quick", "--out", str(bad["folder"] / "r"), "--json", str(bad["folder"])])
    assert not (bad["folder"] / "r").exists()


def test_cli_doc_names_existing_tests():
    """Every test docs/bad-inputs-cli.md names exists (the catalogue cannot point at nothing)."""
    import ast
    import re
    from pathlib import Path

    root = Path(__file__).parents[3]
    text = (root / "docs" / "bad-inputs-cli.md").read_text()
    named = set(re.findall(r"`(?!tests/)((?:\w+/)+test_\w+\.py)::(test_\w+)`", text))
    assert len(named) >= 20
    for module, name in named:
        tree = ast.parse((root / "tests" / module).read_text())  # paths under tests/
        assert name in {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}, (module, name)


def test_two_output_flags_of_one_command_may_not_name_one_path(tmp_path, monkeypatch):
    """--out plots --json plots (a new folder) used to run the whole benchmark, write the JSON as the file
    'plots' and then fail; now every command refuses it first."""
    import agents.benchmark.harness
    import agents.cli.render as render
    import agents.tools.bench

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    monkeypatch.setattr(render, "_Runner", _never)
    monkeypatch.setattr(agents.tools.bench, "run_bench", _never)
    monkeypatch.chdir(tmp_path)
    for argv, message in (
            (["evaluate", "--policies", "fl-speed", "--out", "plots", "--json", "plots"],
             "vfl evaluate: --json and --out name the same path 'plots'"),
            (["evaluate", "--policies", "fl-speed", "--csv", "r.csv", "--summary-csv", "./r.csv"],
             "vfl evaluate: --csv and --summary-csv name the same path './r.csv'"),
            (["render", "--out", "a.png", "--json", "a.png"], "--out and --json name the same path 'a.png'"),
            (["bench", "--json", "b.json", "--table", "b.json"], "--json and --table name the same path"),
            (["reproduce", "--quick", "--out", "r", "--json", "r"],
             "--out and --json name the same path 'r'")):
        with pytest.raises(SystemExit, match=message):
            cli(argv)
    assert not list(tmp_path.iterdir())


def test_evaluate_refuses_a_formation_for_one_follower(monkeypatch):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    with pytest.raises(SystemExit, match="vfl evaluate: --formation wedge needs --n-followers > 1"):
        cli(["evaluate", "--policies", "observer", "--formation", "wedge"])
