"""Every ``python`` block of docs/clients.md runs as it is, from the repository root."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "clients.md").read_text(), flags=re.S)
#: a block whose client is missing here is skipped: the package it imports, and where it is installed
CLIENTS = {"ray": "make test-rllib", "torchrl": "make test-clients", "benchmarl": "make test-clients",
           "stable_baselines3": "pip install .[train]", "moviepy": "pip install moviepy, for RecordVideo"}


@pytest.mark.parametrize("code", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_docs_block_runs(code, tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, env=env)
    missing = re.search(r"No module named '(\w+)|(\w+) is not installed", done.stderr)
    name = missing and (missing.group(1) or missing.group(2))
    if done.returncode and name in CLIENTS:
        pytest.skip(f"{name} is not installed ({CLIENTS[name]})")
    assert done.returncode == 0, done.stderr[-3000:]


def test_docs_have_a_block_per_client():
    assert len(BLOCKS) >= 7
