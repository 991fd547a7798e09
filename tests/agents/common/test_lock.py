"""agents.common.lock: one command per folder; the lock goes with the process that held it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from agents.common.lock import LOCK_NAME, folder_lock


def test_a_held_folder_is_refused_naming_the_flag_the_folder_and_the_holder(tmp_path):
    with folder_lock("--out", tmp_path, "a search"):
        with pytest.raises(ValueError) as e, folder_lock("--out", tmp_path):
            pass
    import os

    assert f"--out {str(tmp_path)!r} is in use by another command (PID {os.getpid()})" in str(e.value)


def test_the_lock_is_free_again_after_the_block_and_after_an_error(tmp_path):
    with pytest.raises(RuntimeError), folder_lock("--out", tmp_path):
        raise RuntimeError("boom")
    with folder_lock("--out", tmp_path):
        assert (tmp_path / LOCK_NAME).is_file()
    assert not (tmp_path / LOCK_NAME).exists()  # the folder as it was


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    code = textwrap.dedent(f"""
        import os, sys
        from agents.common.lock import folder_lock
        with folder_lock("--out", {str(tmp_path)!r}):
            print("held", flush=True)
            sys.stdin.readline()
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(ValueError, match=rf"PID {proc.pid}\)"), folder_lock("--out", tmp_path):
            pass
    finally:
        proc.kill()
        proc.wait()
    assert (tmp_path / LOCK_NAME).read_text().strip() == str(proc.pid)  # left behind, but not held
    with folder_lock("--out", tmp_path):
        pass
