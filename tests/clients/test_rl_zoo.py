"""RL Zoo: ``python -m rl_zoo3.train`` with the project's own hyperparameter file, as it is."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.clients.conftest import ENV_ID

pytest.importorskip("rl_zoo3", reason="RL Zoo is not installed (make test-clients)")

ROOT = Path(__file__).resolve().parents[2]


#: small settings for the test (every other key comes from the file as it is)
SMALL = {"ppo": ["n_envs:2", "n_steps:32", "batch_size:32", "n_epochs:1"],
         "ppo_lstm": ["n_envs:2", "n_steps:32", "batch_size:32", "n_epochs:1"],
         "sac": ["n_envs:2", "learning_starts:64", "batch_size:32", "buffer_size:1000", "gradient_steps:1"],
         "td3": ["n_envs:2", "learning_starts:64", "batch_size:32", "buffer_size:1000", "gradient_steps:1"]}


@pytest.mark.parametrize("algo", sorted(SMALL))
def test_rl_zoo_train_reads_our_hyperparameter_file(tmp_path, algo):
    conf = ROOT / "agents" / "hyperparams" / f"{algo}.yml"
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID, "--conf-file", str(conf),
           "--gym-packages", "vfl_env", "-n", "128", "--eval-freq", "-1", "--seed", "0",
           "--log-folder", str(tmp_path), "--device", "cpu", "--n-eval-envs", "1",
           "--hyperparams", *SMALL[algo]]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    models = list(tmp_path.rglob(f"{ENV_ID.replace('/', '-')}.zip"))
    assert models, f"no model saved under {tmp_path}: {sorted(p.name for p in tmp_path.rglob('*'))}"


def test_our_trainer_reads_the_same_file():
    """Every key the zoo passes on is an algorithm keyword, and ``vfl train`` reads the zoo's wrappers
    and strings as its own settings."""
    import inspect

    import yaml
    from stable_baselines3 import PPO

    from agents.training.train import load_hyperparams

    raw = yaml.safe_load((ROOT / "agents" / "hyperparams" / "ppo.yml").read_text())[ENV_ID]
    zoo_keys = {"n_timesteps", "policy", "n_envs", "normalize", "env_wrapper", "vec_env_wrapper",
                "frame_stack", "callback", "env_kwargs", "policy_kwargs", "noise_type", "noise_std"}
    assert set(raw) - zoo_keys <= set(inspect.signature(PPO.__init__).parameters)
    assert isinstance(raw["policy_kwargs"], str), "RL Zoo evaluates policy_kwargs from a string"
    lengths = [kw["length"] for item in raw["env_wrapper"] for name, kw in item.items()
               if name == "agents.policies.wrappers.HistoryObservation"]
    hp = load_hyperparams("ppo", "single")
    assert [hp["history"]] == lengths
    assert not isinstance(hp["policy_kwargs"], str) and not isinstance(hp["normalize"], str)
