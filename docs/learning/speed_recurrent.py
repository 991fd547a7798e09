"""Env steps per second of sb3-contrib's RecurrentPPO on the training env of ``vfl train`` (a measurement
for planning same-budget runs; vfl train has no RecurrentPPO yet).

The env is the single-follower training env of agents/hyperparams/ppo.yml (64 envs in 16 scenario
groups re-drawn every 3 rollouts, slot-error features, the reward shaping, VecNormalize), with a history
of 1 frame (the LSTM is the memory), MlpLstmPolicy 128x128 tanh + LSTM 128, the PPO settings of the file.

    python docs/learning/speed_recurrent.py --steps 65536 --out /work/runs/rppo-speed.json
"""

from __future__ import annotations

import argparse
import json
import time


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=65536)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    ns = parser.parse_args()
    import torch
    import torch.nn as nn
    from sb3_contrib import RecurrentPPO

    from agents.training.args import TrainArgs
    from agents.training.build import make_train_env
    from agents.training.build import observation_names as _observation_names
    from agents.training.build import wrap as _wrap
    from agents.training.scenario_env import RedrawCallback
    from agents.training.zoo import load_hyperparams

    torch.set_num_threads(1)
    args = TrainArgs(seed=ns.seed)
    hp = load_hyperparams("ppo", "single")
    n_envs = int(hp["n_envs"])
    raw = make_train_env(args, n_envs, hp)
    venv = _wrap(raw, hp, 1, float(hp["gamma"]), names=_observation_names(args))
    model = RecurrentPPO("MlpLstmPolicy", venv, n_steps=int(hp["n_steps"]),
                         batch_size=int(hp["batch_size"]), n_epochs=int(hp["n_epochs"]),
                         gamma=float(hp["gamma"]), gae_lambda=float(hp["gae_lambda"]),
                         learning_rate=float(hp["learning_rate"]), clip_range=float(hp["clip_range"]),
                         ent_coef=0.0, max_grad_norm=0.5, seed=ns.seed, device="cpu",
                         policy_kwargs=dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.0,
                                            lstm_hidden_size=128))
    start = time.perf_counter()
    model.learn(ns.steps, callback=RedrawCallback(raw, 3))
    wall = time.perf_counter() - start
    out = {"algo": "RecurrentPPO (sb3-contrib)", "env_steps": int(model.num_timesteps),
           "wall_s": round(wall, 1),
           "env_steps_per_s": round(model.num_timesteps / wall, 1), "torch_threads": 1, "n_envs": n_envs}
    print(json.dumps(out))
    if ns.out:
        with open(ns.out, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
