"""Bring your own follower: ``vfl evaluate`` run as a user would, from the user's own folder.

Every command runs as a subprocess with the user's folder as its working directory and ``python -P``
(the current folder is not put on ``sys.path``, as for the ``vfl`` console script); ``PYTHONPATH``
holds only the repository root, standing in for the installed package.  The file, the commands,
the error text and the Python block of ``docs/policies.md`` are checked against what runs.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
DOC = ROOT / "docs" / "policies.md"
EXAMPLE = ROOT / "examples" / "my_follower.py"
#: a small benchmark: one maneuver, one slot, one noise level, 40 steps
SMALL = ["--maneuvers", "paper", "--slots", "1.5,1", "--noise", "0", "--max-steps", "40", "--no-progress-bar"]


def vfl(args: list[str], cwd: Path, check: bool = True) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-P", "-m", "agents.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def _after_marker(marker: str, lang: str) -> str:
    text = DOC.read_text()
    return _blocks(text[text.index(marker):], lang)[0]


@pytest.fixture
def user(tmp_path) -> Path:
    """The user's folder, holding a copy of examples/my_follower.py."""
    shutil.copy(EXAMPLE, tmp_path / "my_follower.py")
    return tmp_path


def test_the_user_folder_is_not_on_sys_path(user):
    """Without it, every other test here would pass without the current-folder fallback."""
    proc = subprocess.run([sys.executable, "-P", "-c", "import my_follower"], cwd=user,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True)
    assert proc.returncode != 0 and "No module named 'my_follower'" in proc.stderr


def test_a_file_policy_with_an_alias(user):
    proc = vfl(["evaluate", "--policies", "mine=./my_follower.py:make", "observer-tuned", "--seeds", "1",
                *SMALL, "--json", "out.json", "--compare", "mine", "--against", "observer-tuned"], user)
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| ") and "| mine |" in line]
    assert rows, proc.stdout
    assert "noise (px)" in proc.stdout and "my_follower.py" not in proc.stdout
    assert "mine against the best of observer-tuned" in proc.stdout
    records = json.loads((user / "out.json").read_text())["records"]
    assert {r["policy"] for r in records} == {"mine", "observer-tuned"}
    assert all(r["steps"] == 40 and r["noise_std"] == 0 for r in records)


def test_a_module_policy_and_custom_maneuvers(user):
    (user / "my_maneuver.py").write_text(
        "def zigzag(t):\n    return 1.0, (0.3 if int(t) % 4 < 2 else -0.3)\n")
    (user / "mymod.py").write_text("def slow(t):\n    return 0.6, 0.0\n")
    proc = vfl(["evaluate", "--policies", "mine=my_follower:make", "--seeds", "1", *SMALL,
                "--maneuvers", "zig=./my_maneuver.py:zigzag", "mymod:slow", "--json", "out.json"], user)
    assert "| mine |" in proc.stdout
    header = next(line for line in proc.stdout.splitlines() if line.startswith("| policy | noise (px) | zig"))
    assert header.split("|")[3:5] == [" zig ", " slow "]
    records = json.loads((user / "out.json").read_text())["records"]
    assert sorted(r["maneuver"] for r in records) == ["slow", "zig"]


def test_a_wrong_maneuver_fails_before_the_run(user):
    (user / "bad.py").write_text("def one(t):\n    return 1.0\n")
    proc = vfl(["evaluate", "--policies", "observer", "--seeds", "1", *SMALL, "--maneuvers", "./bad.py:one"],
               user, check=False)
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines()[-1].startswith(
        "vfl evaluate: maneuver './bad.py:one': maneuver callable must map t (float, seconds) -> (v, w)")


def test_the_wrong_shape_error_is_the_documented_one(user):
    text = EXAMPLE.read_text().replace(
        "actions = np.stack([v / self.v_max, w / self.w_max], axis=1)",
        "actions = np.array([v[0] / self.v_max, w[0] / self.w_max])  # one row: the usual slip")
    assert text != EXAMPLE.read_text()
    (user / "my_follower.py").write_text(text)
    proc = vfl(["evaluate", "--policies", "mine=./my_follower.py:make", "observer-tuned", "--seeds", "5",
                *SMALL, "--csv", "never.csv"], user, check=False)
    assert proc.returncode != 0 and not (user / "never.csv").exists()
    documented = _after_marker("the error vfl evaluate prints", "text").strip()
    assert proc.stderr.strip().splitlines()[-1] == documented


def test_bad_specs_give_the_documented_errors(user):
    documented = _blocks(DOC.read_text().split("what it cannot find it says")[1], "text")[0].splitlines()
    for spec, line in zip(["nomod:make", "./my_follower.py:mak"], documented):
        proc = vfl(["evaluate", "--policies", spec, "--seeds", "1", *SMALL], user, check=False)
        assert proc.returncode != 0
        assert proc.stderr.strip().splitlines()[-1] == line.replace("/tmp/u", str(user))


@pytest.mark.parametrize("policies, message", [
    (["a=observer", "a=fl-tuned"], "vfl evaluate: --policies: policy names must be distinct, got ['a']"),
    (["observer", "observer"], "policy names must be distinct, got ['observer']"),
    (["mine="], "nothing after 'mine='"),
    (["pid"], "policy must be one of"),
    (["sb3:x:make"], "no SB3 model at 'x:make'"),  # sb3: is reserved, never a module 'sb3'
])
def test_refusals(user, policies, message):
    proc = vfl(["evaluate", "--policies", *policies, "--seeds", "1", *SMALL], user, check=False)
    assert proc.returncode != 0 and message in proc.stderr, proc.stderr


def test_compare_names_a_label(user):
    proc = vfl(["evaluate", "--policies", "mine=./my_follower.py:make", "observer", "--seeds", "1", *SMALL,
                "--compare", "./my_follower.py:make"], user, check=False)
    assert proc.returncode != 0
    assert "is not one of the --policies labels ['mine', 'observer']" in proc.stderr


def test_help_lists_the_policy_specs(user):
    out = " ".join(vfl(["evaluate", "--help"], user).stdout.split())
    assert "path/to/file.py:factory" in out and "NAME=SPEC" in out and "observer-tuned" in out


def test_the_documented_file_is_the_example():
    assert _after_marker("the next block is examples/my_follower.py", "python") == EXAMPLE.read_text()


def test_the_documented_python_api_runs(user):
    block = _after_marker("the next block runs in tests/agents/policies/test_byo.py", "python")
    (user / "api.py").write_text(block)
    proc = subprocess.run([sys.executable, "api.py"], cwd=user, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr
    assert "| mine |" in proc.stdout and re.search(r"best: (mine|observer-tuned) \d", proc.stdout)
    written = sorted(p.name for p in (user / "plots").iterdir())
    assert written == ["error_noise0px.png", "trajectories_noise0px.png"]


def test_the_readme_commands_run(user, tmp_path):
    """The README's three commands, from a fresh folder holding examples/ (as the repo root does);
    the evaluate gets the small benchmark's flags appended (the full one is a minute)."""
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Bring your own follower"):]
    block = _blocks(section, "bash")[0]
    commands = [line.split("  #")[0].strip() for line in block.splitlines()
                if line.strip() and not line.startswith("#")]
    assert len(commands) == 3 and commands[1].startswith("vfl evaluate --policies mine=./my_follower.py:make")
    root = tmp_path / "fresh"
    (root / "examples").mkdir(parents=True)
    shutil.copy(EXAMPLE, root / "examples")
    setup, evaluate, look = commands
    subprocess.run(setup, shell=True, cwd=root, check=True)
    folder = root / re.search(r"cd (\S+)", setup).group(1)
    proc = vfl([*evaluate.split()[1:], "--seeds", "1", *SMALL], folder)
    assert "| mine |" in proc.stdout
    listing = subprocess.run(look, shell=True, cwd=folder, capture_output=True, text=True, check=True)
    assert "error_noise0px.png" in listing.stdout and "trajectories_noise0px.png" in listing.stdout
