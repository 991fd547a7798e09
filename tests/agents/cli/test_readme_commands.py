"""The README's user commands, run verbatim as a user runs them.

Every fenced shell block of README.md is run as it is printed (one ``bash -e`` script per block, so a
``cd`` carries to the next line), with ``vfl`` on ``PATH`` as after ``. .venv/bin/activate``, in the folder
the README names for it: "from the repository root" is a fresh folder holding a copy of the
repository's ``examples/`` (what the commands read there), so the run leaves the checkout as it was.
Only the commands of :data:`SKIP` are left out, each with its reason; a block or a command added to the
README runs here unless it is added there.  :data:`INLINE` holds the cheap commands the README's text
gives in backticks (outside a block), run the same way.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
README = ROOT / "README.md"

#: README commands not run here, each with why
SKIP = {
    "make evaluate": "takes minutes from a fresh clone: it creates .venv (torch, SB3, ...) and runs the "
                     "whole default benchmark with the learned follower; `make test-wheel` runs vfl "
                     "evaluate from an installed wheel, and the next block's vfl evaluate runs here verbatim",
    "make test": "is the test suite this test is part of (it would run itself, for many minutes)",
}

#: the folder each phrase of the README names, made fresh for a block
FOLDERS = {"from the repository root": ("examples",), "outside a clone": ()}

#: what a command's own comment promises, checked in the block's output
EXPECT = {
    "vfl evaluate --policies mine=./my_follower.py:make observer-tuned fl-tuned --out plots":
        ("| mine |", "| observer-tuned |", "| fl-tuned |"),
    "ls plots": ("error_noise0px.png", "trajectories_noise0px.png", "error_noise1px.png",
                 "trajectories_noise1px.png"),
}

#: cheap commands from the README's text: (command, the folder phrase, what its output holds)
INLINE = (
    ("vfl example --out mine", "outside a clone", ("my_follower.py",)),
    ("vfl info", "outside a clone", ("vfl-env", "my_follower.py")),
)


def _blocks(text: str) -> list[tuple[str, str]]:
    """``(the text before it, the block)`` of every fenced shell block."""
    out = []
    for m in re.finditer(r"^```(?:bash|sh|shell|console)\n(.*?)^```", text, flags=re.S | re.M):
        out.append((text[:m.start()], m.group(1)))
    return out


def _command(line: str) -> str:
    """A line without its trailing comment (``  # ...``)."""
    return re.split(r"\s+#\s", line, maxsplit=1)[0].strip()


def _folder(before: str, tmp_path: Path) -> Path:
    """A fresh folder of the kind the README names in the paragraph before a block."""
    paragraph = before.rstrip().rsplit("\n\n", 1)[-1].lower()
    named = [phrase for phrase in FOLDERS if phrase in paragraph]
    assert named, (f"the README does not say from which folder to run the block after {paragraph[-120:]!r}; "
                   f"say one of {list(FOLDERS)} (or add its phrase to FOLDERS here)")
    folder = tmp_path / named[0].replace(" ", "-")
    folder.mkdir()
    for name in FOLDERS[named[0]]:
        shutil.copytree(ROOT / name, folder / name, ignore=shutil.ignore_patterns("__pycache__"))
    return folder


def _run(script: str, cwd: Path) -> subprocess.CompletedProcess:
    bindir = Path(sys.executable).parent
    assert (bindir / "vfl").exists(), f"no vfl next to {sys.executable}: install the package (make setup)"
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg"}
    env.pop("PYTHONPATH", None)
    return subprocess.run(["bash", "-e", "-c", script], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=600)


def test_the_readme_has_the_blocks_and_commands_this_test_knows():
    text = README.read_text()
    commands = {_command(line) for _, block in _blocks(text) for line in block.splitlines() if line.strip()}
    assert set(SKIP) <= commands, f"SKIP names commands the README no longer has: {set(SKIP) - commands}"
    gone = set(EXPECT) - commands
    assert not gone, f"EXPECT names commands the README no longer has: {gone}"
    for command, _, _ in INLINE:
        assert f"`{command}`" in text, f"the README no longer gives `{command}`"


@pytest.mark.parametrize("index", range(len(_blocks(README.read_text()))))
def test_a_readme_block_runs_verbatim(index, tmp_path):
    before, block = _blocks(README.read_text())[index]
    lines = [line for line in block.splitlines() if line.strip()]
    run = [line for line in lines if _command(line) not in SKIP]
    if not run:
        pytest.skip("; ".join(f"{_command(line)}: {SKIP[_command(line)]}" for line in lines))
    proc = _run("\n".join(run) + "\n", _folder(before, tmp_path))
    assert proc.returncode == 0, (f"README block {index} failed:\n{block}\n{proc.stdout[-2000:]}\n"
                                  f"{proc.stderr[-4000:]}")
    for line in run:
        for expected in EXPECT.get(_command(line), ()):
            assert expected in proc.stdout, (f"{_command(line)!r} printed no {expected!r}:\n"
                                             f"{proc.stdout[-3000:]}")


@pytest.mark.parametrize("command, where, expected", INLINE, ids=[c for c, _, _ in INLINE])
def test_an_inline_readme_command_runs_verbatim(command, where, expected, tmp_path):
    folder = tmp_path / "user"
    folder.mkdir()
    for name in FOLDERS[where]:
        shutil.copytree(ROOT / name, folder / name)
    proc = _run(command, folder)
    assert proc.returncode == 0, f"{command!r} failed:\n{proc.stderr[-4000:]}"
    printed = proc.stdout + proc.stderr
    for text in expected:
        assert text in printed, f"{command!r} printed no {text!r}:\n{printed[-3000:]}"
    if command == "vfl example --out mine":  # "writes the same my_follower.py into mine/"
        example = (ROOT / "examples" / "my_follower.py").read_text()
        assert (folder / "mine" / "my_follower.py").read_text() == example
