"""The one output rule of agents/common/paths.py: regular files and new paths atomic, symlinks followed,
FIFOs and character devices written through in place (never replaced), sockets refused, own streams
written into, unwritable places (``/proc/x``) refused before any work, stale temp files removed."""

import os
import socket
import stat
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import pytest

from agents.cli import main as cli
from agents.common.paths import (
    TEMP_TAG,
    atomic_path,
    check_distinct,
    check_output_dir,
    check_output_file,
    write_json,
    write_text,
)


def _never(*_args, **_kwargs):
    raise AssertionError("the work started before the output paths were checked")


def test_a_fifo_is_written_through_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "fifo1"
    os.mkfifo(fifo)
    assert check_output_file("--json", fifo) == fifo
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    write_json(fifo, {"a": 1})
    reader.join(timeout=30)
    assert got == ['{\n "a": 1\n}\n']
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo1"]


def test_dev_null_is_written_through_and_stays_a_device():
    before = os.lstat("/dev/null")
    assert check_output_file("--json", "/dev/null") == Path("/dev/null")
    write_json("/dev/null", {"a": 1})
    after = os.lstat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)


def test_dev_stdout_writes_into_the_own_stream(capfd):
    print("table", flush=True)
    check_output_file("--json", "/dev/stdout")
    write_text("/dev/stdout", "json\n")
    assert capfd.readouterr().out == "table\njson\n"


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "sub" / "made.json")
    check_output_file("--json", dangling)
    write_text(dangling, "x")
    assert dangling.is_symlink() and (tmp_path / "sub" / "made.json").read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling.json", "link.json", "real.json", "sub"]


def test_a_socket_is_refused():
    folder = tempfile.mkdtemp(prefix="vs", dir="/tmp")  # a socket path must be short
    path = os.path.join(folder, "s")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(path)
        with pytest.raises(ValueError, match=r"^--json '.*/s' is a socket: refused \(outputs are regular"):
            check_output_file("--json", path)
        with pytest.raises(ValueError, match="is a socket"), atomic_path(path):
            pass
        assert stat.S_ISSOCK(os.lstat(path).st_mode)
    finally:
        sock.close()
        os.unlink(path)
        os.rmdir(folder)


def test_places_that_cannot_be_written_are_refused_by_trying(tmp_path):
    with pytest.raises(ValueError, match=r"^--json '/proc/x/r.json': cannot write there \("):
        check_output_file("--json", "/proc/x/r.json")
    with pytest.raises(ValueError, match=r"^--out '/proc/x': cannot write there \("):
        check_output_dir("--out", "/proc/x")
    deep = tmp_path / "a" / "b" / "r.json"
    assert check_output_file("--json", deep) == deep
    assert not (tmp_path / "a").exists()  # the try leaves nothing
    assert check_output_dir("--out", tmp_path / "c" / "d") and not (tmp_path / "c").exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, flag", [
    (["evaluate", "--policies", "fl-speed", "--out", "/proc/x"], "--out"),
    (["evaluate", "--policies", "fl-speed", "--json", "/proc/x/r.json"], "--json"),
    (["render", "--out", "/proc/x/a.gif"], "--out"),
    (["render", "--out", "OK/a.gif", "--json", "/proc/x/r.json"], "--json"),
    (["reproduce", "--quick", "--out", "/proc/x"], "--out"),
    (["reproduce", "--quick", "--out", "OK/r", "--json", "/proc/x/r.json"], "--json"),
    (["train", "--total-timesteps", "64", "--save-dir", "/proc/x"], "--save-dir"),
    (["train", "--total-timesteps", "64", "--save-dir", "OK/run", "--json", "/proc/x/r.json"], "--json"),
])
def test_every_command_refuses_an_unwritable_place_before_the_run(argv, flag, tmp_path, monkeypatch):
    import agents.benchmark.harness
    import agents.cli.render as render
    import agents.paper.reproduce as reproduce
    import agents.training.build

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    monkeypatch.setattr(render, "_Runner", _never)
    monkeypatch.setattr(reproduce, "simulate", _never)
    monkeypatch.setattr(agents.training.build, "setup", _never)
    argv = [a.replace("OK", str(tmp_path)) for a in argv]
    with pytest.raises(SystemExit, match=f"vfl {argv[0]}: (error: )?{flag} .*cannot write there"):
        cli(argv)
    assert list(tmp_path.iterdir()) == []


def test_two_outputs_through_a_symlink_are_one_path_and_devices_may_repeat(tmp_path):
    (tmp_path / "a.json").write_text("")
    (tmp_path / "b.json").symlink_to(tmp_path / "a.json")
    with pytest.raises(ValueError, match="--csv and --json name the same path"):
        check_distinct({"--csv": tmp_path / "a.json", "--json": tmp_path / "b.json"})
    check_distinct({"--csv": "/dev/null", "--json": "/dev/null", "--out": "/dev/stdout",
                    "--x": "/dev/stdout"})
    with pytest.raises(ValueError, match=r"--json '.*m.yml' is the --hyperparams file, which this run reads"):
        check_distinct({"--json": tmp_path / "m.yml"}, {"the --hyperparams file": tmp_path / "m.yml"})


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temp_files_of_the_same_target_are_removed(tmp_path):
    target = tmp_path / "r.json"
    stale = tmp_path / f".r.json.{TEMP_TAG}{_dead_pid()}_abcd1234.json"  # a SIGKILLed writer's leftover
    stale.write_text("")
    live = tmp_path / f".r.json.{TEMP_TAG}{os.getppid()}_abcd1234.json"  # a running writer's: kept
    live.write_text("")
    other = tmp_path / f".s.json.{TEMP_TAG}{_dead_pid()}_abcd1234.json"  # another target's: kept
    other.write_text("")
    write_text(target, "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["r.json", live.name, other.name])


def test_a_killed_write_leaves_a_temp_file_the_next_run_removes(tmp_path):
    target = tmp_path / "r.json"
    code = ("import os, signal, sys; from agents.common.paths import atomic_path\n"
            f"with atomic_path({str(target)!r}) as tmp:\n"
            "    tmp.write_text('half'); os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parents[3])
    assert proc.returncode == -9
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(f".r.json.{TEMP_TAG}")
    write_text(target, "whole")
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"] and target.read_text() == "whole"


def test_evaluate_refuses_an_output_that_is_one_of_its_inputs(tmp_path, monkeypatch):
    import agents.benchmark.harness

    monkeypatch.setattr(agents.benchmark.harness, "run", _never)
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_text("model")
    with pytest.raises(SystemExit, match=r"^vfl evaluate: --json '.*run/model.zip' is an input of --policies "
                                         r"sb3:.*\(model.zip\), which this run reads"):
        cli(["evaluate", "--policies", f"sb3:{run}", "--json", str(run / "model.zip")])
    mine = tmp_path / "mine.py"
    mine.write_text("def make(env):\n    pass\n")
    with pytest.raises(SystemExit, match=r"--csv '.*mine.py' is the file of --policies .*mine.py:make"):
        cli(["evaluate", "--policies", f"{mine}:make", "--csv", str(mine)])
    assert (run / "model.zip").read_text() == "model" and mine.read_text().startswith("def make")
