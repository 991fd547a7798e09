"""RL Zoo: ``python -m rl_zoo3.train`` with the project's own hyperparameter file, as it is."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.clients.conftest import ENV_ID

pytest.importorskip("rl_zoo3", reason="RL Zoo is not installed (make test-clients)")

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("algo", ["ppo"])
def test_rl_zoo_train_reads_our_hyperparameter_file(tmp_path, algo):
    conf = ROOT / "agents" / "hyperparams" / f"{algo}.yml"
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID, "--conf-file", str(conf),
           "--gym-packages", "vfl_env", "-n", "128", "--eval-freq", "-1", "--seed", "0",
           "--log-folder", str(tmp_path), "--device", "cpu", "--n-eval-envs", "1",
           # small rollouts for the test; every other key comes from the file as it is
           "--hyperparams", "n_envs:2", "n_steps:32", "batch_size:32", "n_epochs:1"]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    models = list(tmp_path.rglob(f"{ENV_ID.split('/')[-1]}.zip"))
    assert models, f"no model saved under {tmp_path}: {sorted(p.name for p in tmp_path.rglob('*'))}"


def test_our_trainer_reads_the_same_file():
    """``vfl train``'s loader reads the zoo-convention file and builds the same algorithm keywords."""
    pytest.importorskip("torch", reason="torch is not installed (pip install .[train])")
    from agents.train import load_hyperparams

    hp = load_hyperparams("ppo", "single")
    assert isinstance(hp["policy_kwargs"], str), "RL Zoo evaluates policy_kwargs from a string"
    assert "env_wrapper" in hp or "vec_env_wrapper" in hp, "the policy input wrappers, in zoo form"
