"""The wheel holds what the commands read by default (the shipped follower and tuned settings, the
hyperparameter files, the examples), its version is vfl_env.__version__ and it installs ``vfl``.

Built without installing (slow by its folder: a subprocess), from a copy of the sources, so that the
checkout gets no build/ folder."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import vfl_env

ROOT = Path(__file__).resolve().parents[3]


def _shipped() -> set[str]:
    """Every file the commands read from the package by default, as wheel paths."""
    agents = ROOT / "agents"
    files = [p for p in (agents / "pretrained").iterdir() if p.is_file()]
    files += sorted((agents / "hyperparams").glob("*.yml")) + sorted((agents / "examples").glob("*.py"))
    return {p.relative_to(ROOT).as_posix() for p in files}


@pytest.fixture(scope="module", name="wheel")
def wheel_fixture(tmp_path_factory):
    pytest.importorskip("build", reason="python -m build: the dev extra installs it")
    src = tmp_path_factory.mktemp("src")
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc", "*.egg-info")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    for name in ("vfl_env", "baselines", "agents"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out),
                           str(src)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (path,) = out.glob("*.whl")
    return path


def test_the_wheel_holds_the_shipped_files(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = _shipped()
    assert {"agents/pretrained/model.zip", "agents/pretrained/vecnormalize.pkl",
            "agents/pretrained/observer-tuned.json", "agents/pretrained/fl-tuned.json",
            "agents/hyperparams/ppo.yml", "agents/examples/my_follower.py"} <= shipped
    assert shipped <= names, sorted(shipped - names)
    assert {"agents/cli/info.py", "agents/cli/example.py", "vfl_env/sim/kernel.py",
            "baselines/__init__.py"} <= names
    assert not [n for n in names if "__pycache__" in n or n.endswith((".nbi", ".nbc"))]


def test_the_wheel_version_and_entry_point(wheel):
    assert wheel.name.startswith(f"vfl_env-{vfl_env.__version__}-")
    with zipfile.ZipFile(wheel) as zf:
        info = next(n for n in zf.namelist() if n.endswith(".dist-info/METADATA"))
        metadata = zf.read(info).decode()
        entry = zf.read(info.replace("METADATA", "entry_points.txt")).decode()
    assert f"\nVersion: {vfl_env.__version__}\n" in metadata
    assert 'Provides-Extra: train' in metadata and "vfl = agents.cli:main" in entry
