"""Checkpoints of ``vfl train`` that a resumed run continues from bit-identically.

A checkpoint is taken at a rollout boundary, after the algorithm has learned from every step taken so
far (SB3's own ``CheckpointCallback`` saves in the middle of a rollout, before the update on it, so a
resumed run could not redo that update).  The files of the checkpoint at ``N`` env steps, in
``save_dir/checkpoints``, each written atomically (:func:`agents.common.paths.atomic_path`), the model last:

``model_state_N_steps.pkl``
    what the model zip does not hold: the RNG states (python ``random``, numpy's global generator,
    torch's CPU generator, the action space's generator), the state of every layer of the training
    VecEnv (the scenario draw counter, base seed, sub-envs with their world arrays and per-env
    episode counters, the monitor's running returns, the reward shaper's last actions, the history
    frames, the normaliser's running returns; ``cloudpickle``, so custom maneuvers go along), the
    same for the eval env, and the counters of the callbacks (re-draw rollouts, eval calls);
``model_replay_buffer_N_steps.pkl``
    SAC and TD3: the replay buffer (``save_replay_buffer``);
``model_vecnormalize_N_steps.pkl``
    the VecNormalize statistics (SB3's own format, for loading a checkpoint as a policy);
``model_N_steps.zip``
    the model (parameters, optimiser states, step and update counters, the last observation and
    episode starts); it exists only once the files above are complete.

:func:`restore` puts a loaded model, its envs and callbacks back in that state; ``model.learn``
with ``reset_num_timesteps=False`` then takes the same steps as the uninterrupted run.  Not covered:
gSDE exploration (``use_sde``: its noise matrix is re-drawn at each rollout start), and a checkpoint
folder written before this format (no state file: the resumed envs restart their episodes).
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.common.paths import atomic_path

__all__ = ["RolloutCheckpoint", "checkpoint_files", "env_state", "set_env_state", "rng_state",
           "set_rng_state", "restore"]

#: per-layer attributes that are structure, not state (the chain is rebuilt the same way on resume)
_STRUCTURE = ("venv", "class_attributes")


def checkpoint_files(folder: Path, steps: int) -> dict[str, Path]:
    """The paths of the checkpoint at ``steps`` env steps in ``folder``."""
    return {"state": folder / f"model_state_{steps}_steps.pkl",
            "replay_buffer": folder / f"model_replay_buffer_{steps}_steps.pkl",
            "vecnormalize": folder / f"model_vecnormalize_{steps}_steps.pkl",
            "model": folder / f"model_{steps}_steps.zip"}


def _layers(venv) -> list:
    out = [venv]
    while hasattr(out[-1], "venv"):
        out.append(out[-1].venv)
    return out


def env_state(venv) -> list[tuple[str, dict[str, Any]]]:
    """``(class name, attributes)`` of every layer of an SB3 VecEnv chain, outermost first."""
    return [(type(layer).__name__, {k: v for k, v in vars(layer).items() if k not in _STRUCTURE})
            for layer in _layers(venv)]


def set_env_state(venv, state: list[tuple[str, dict[str, Any]]]) -> None:
    """Put :func:`env_state` back into a chain built the same way (``ValueError`` if it is not).

    Arrays are copied into the live ones, so that the views an env keeps of its world's buffers
    (``FollowTheLeaderVectorEnv._actions`` is ``world.action[:, 0]``) stay views; a
    :class:`~agents.training.scenario_env.ScenarioVecEnv` first rebuilds the scenario draw of the state."""
    layers = _layers(venv)
    names = [type(layer).__name__ for layer in layers]
    if names != [name for name, _ in state]:
        raise ValueError(f"checkpoint env layers {[n for n, _ in state]} differ from this run's {names}")
    for layer, (_, attributes) in zip(layers, state):
        if getattr(type(layer), "load_draw", None) is not None:  # not forwarded by a wrapper
            layer.load_draw(attributes["draw"])
        _load_into(layer, attributes)


def _stateful(value: Any) -> bool:
    """An object whose attributes are restored one by one (an env, a world), not replaced."""
    import dataclasses
    import types

    from gymnasium import spaces

    return (hasattr(value, "__dict__") and not dataclasses.is_dataclass(value)
            and not isinstance(value, (type, types.FunctionType, spaces.Space, np.random.Generator)))


def _load_into(live: Any, saved: dict[str, Any]) -> None:
    own = vars(live)
    derived = getattr(type(live), "_derived", ())  # views of other attributes (vfl_env.sim.World)
    for key, value in saved.items():
        if key in derived:
            continue
        current = own.get(key)
        if (isinstance(current, np.ndarray) and isinstance(value, np.ndarray) and current.flags.writeable
                and current.shape == value.shape and current.dtype == value.dtype):
            np.copyto(current, value)
        elif (isinstance(current, list) and isinstance(value, list) and len(current) == len(value)
              and value and all(_stateful(v) and type(v) is type(c) for c, v in zip(current, value))):
            for c, v in zip(current, value):
                _load_into(c, vars(v))
        elif _stateful(value) and type(current) is type(value):
            _load_into(current, vars(value))
        else:
            own[key] = value


def rng_state(model) -> dict[str, Any]:
    """The generator states a training step draws from."""
    import torch

    space = model.action_space
    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state(),
            "action_space": space.np_random.bit_generator.state}


def set_rng_state(model, state: dict[str, Any]) -> None:
    import torch

    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


class RolloutCheckpoint(BaseCallback):
    """Save a checkpoint at the first rollout start (and at the end of training) at or past every
    multiple of ``every`` env steps; ``extra()`` returns more state to keep (callback counters,
    the eval env)."""

    def __init__(self, every: int, folder: str | Path, extra=None):
        super().__init__()
        self.every = int(every)
        self.folder = Path(folder)
        self.extra = extra or dict
        self.due: int | None = None

    def _on_training_start(self) -> None:
        self.due = (self.num_timesteps // self.every + 1) * self.every  # a resumed run: the next one

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self._maybe_save()

    def _on_training_end(self) -> None:
        self._maybe_save()

    def _maybe_save(self) -> None:
        if self.num_timesteps < self.due:
            return
        self.due = (self.num_timesteps // self.every + 1) * self.every
        self.save()

    def save(self) -> Path:
        import cloudpickle

        model = self.model
        files = checkpoint_files(self.folder, int(model.num_timesteps))
        state = {"format": 1, "num_timesteps": int(model.num_timesteps), "rng": rng_state(model),
                 "env": env_state(model.get_env()), **lstm_state(model), **self.extra()}
        with atomic_path(files["state"]) as tmp, open(tmp, "wb") as fh:
            cloudpickle.dump(state, fh)
        if getattr(model, "replay_buffer", None) is not None:
            with atomic_path(files["replay_buffer"]) as tmp:
                model.save_replay_buffer(tmp)
        normalize = model.get_vec_normalize_env()
        if normalize is not None:
            with atomic_path(files["vecnormalize"]) as tmp:
                normalize.save(str(tmp))
        with atomic_path(files["model"]) as tmp:
            model.save(tmp)
        return files["model"]


def lstm_state(model) -> dict[str, Any]:
    """RecurrentPPO's LSTM states of the rollout in progress (``_last_lstm_states``, which its load
    resets to zeros) as numpy arrays: ``{"lstm": ((h, c) of the actor, (h, c) of the critic)}``; ``{}``
    for a model without them."""
    states = getattr(model, "_last_lstm_states", None)
    if states is None:
        return {}
    return {"lstm": tuple(tuple(t.detach().cpu().numpy().copy() for t in pair) for pair in states)}


def _set_lstm_state(model, saved: Any) -> None:
    import torch
    from sb3_contrib.common.recurrent.type_aliases import RNNStates

    device = model.device
    pi, vf = (tuple(torch.as_tensor(a, device=device) for a in pair) for pair in saved)
    model._last_lstm_states = RNNStates(pi, vf)


def load_state(model_zip: Path) -> dict[str, Any] | None:
    """The state file of the checkpoint whose model is ``model_zip`` (None: an older checkpoint)."""
    import pickle
    import re

    match = re.fullmatch(r"model_(\d+)_steps\.zip", model_zip.name)
    path = checkpoint_files(model_zip.parent, int(match.group(1)))["state"] if match else None
    if path is None or not path.is_file():
        return None
    with open(path, "rb") as fh:
        return pickle.load(fh)


def restore(model, state: dict[str, Any], model_zip: Path) -> None:
    """Put ``state`` (of :func:`load_state`) and the replay buffer next to ``model_zip`` back into
    ``model`` and its training env; call it after the model is loaded and just before ``learn``."""
    files = checkpoint_files(model_zip.parent, int(state["num_timesteps"]))
    if hasattr(model, "load_replay_buffer"):
        if not files["replay_buffer"].is_file():
            raise ValueError(f"checkpoint {str(model_zip)!r} has no replay buffer "
                             f"{str(files['replay_buffer'])!r}")
        model.load_replay_buffer(files["replay_buffer"])
    set_env_state(model.get_env(), state["env"])
    set_rng_state(model, state["rng"])
    if state.get("lstm") is not None:
        _set_lstm_state(model, state["lstm"])
