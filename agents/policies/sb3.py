"""A saved Stable-Baselines3 follower as a policy with SB3's ``predict`` (scored like the baselines).

``SB3Policy.load(path)`` reads a run directory of ``vfl train`` (``model.zip`` and
``vecnormalize.pkl``) or a model ``.zip`` (normalisation statistics from ``vecnormalize.pkl``, or
``<stem>_vecnormalize.pkl``, next to it, if present).  A model whose ``vfl_meta`` names a
normaliser refuses to load without it, and a truncated or foreign normaliser file is refused, each
with a ``ValueError`` naming the file.  The model's ``vfl_meta`` (written by
:func:`agents.training.train.main`) names the observation entries it was trained on and its history length;
:meth:`SB3Policy.check_env` refuses an env whose observation differs, with a ``ValueError`` naming
both.  A model trained elsewhere (no ``vfl_meta``) must have exactly the env's observation shape.

``predict(obs, state, episode_start, deterministic)`` takes the env's raw observation ``(D,)`` or
``(B, D)``; ``state`` carries the observation-and-action history (:class:`agents.policies.history.History`)
as a ``(B, H)`` array, and ``episode_start`` (or ``state=None``) restarts it, as SB3's
``evaluate_policy`` does for recurrent policies (with a state and ``episode_start=None`` no row
restarts, as in sb3-contrib).

**Deterministic actions are a numpy pass** (:class:`NumpyActor`): the model's actor network
(PPO/A2C: ``mlp_extractor.policy_net`` and ``action_net``, the Gaussian's mean; SAC: ``latent_pi``,
``mu`` and ``tanh``; TD3/DDPG: ``mu``), in float64, each row its own matrix product of one shape
(``numpy.matmul`` over a stack of ``(1, D)`` rows), then SB3's clip or unscale.  So a row's action
does not depend on the batch it came in, torch's thread count or the number of cores (torch's
batched matmuls differ in the last bits with both, up to 3e-7 here), and it agrees with
``model.predict`` to ~1e-6 (float32 against float64 arithmetic).  Across CPU architectures the
BLAS and numpy kernels may still round differently.  sb3-contrib's RecurrentPPO (``MlpLstmPolicy``,
``vfl train --algo ppo_lstm``) is covered too: its one-layer actor LSTM is a numpy step whose
``(h, c)`` per row rides in ``state`` after the history (zeroed where ``episode_start`` is set, as
RecurrentPPO does).  An actor this pass does not cover (another features extractor, gSDE, a layer
other than Linear / Tanh / ReLU / Identity, a deeper LSTM) runs through torch, with a warning saying
why; sampled actions (``deterministic=False``) always do.

**Loading reads the actor from the files** (:mod:`agents.policies.saved`): an MlpPolicy of PPO/A2C,
SAC or TD3/DDPG and its VecNormalize statistics come from the zip's ``data`` JSON and ``policy.pth``
and from ``vecnormalize.pkl`` without SB3's ``load`` or torch (which take about 3 s to build the
optimizer and import torch's compiler); the steps are the same arrays as ``NumpyActor.of(model)``,
so the actions are the same bit for bit.  Anything that reader does not recognise in full loads
through SB3 as before, and the log of ``agents.policies.sb3`` says which at debug level
(``VFL_DEBUG=1 vfl ...`` shows it; :attr:`SB3Policy.loaded_by` holds it too).  The SB3 model itself
(:attr:`SB3Policy.model`) is then loaded on first use (sampled actions, or a caller that wants it).
"""

from __future__ import annotations

import logging
import pickle
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.actor import NumpyActor
from agents.policies.inputs import History, add_features, feature_names
from agents.policies.saved import Saved, Unrecognised, policy_class, read_data, read_normalizer, read_saved
from agents.policies.shipped import PRETRAINED_DIR

__all__ = ["SB3Policy", "NumpyActor", "load_policy", "read_meta", "follower_observation",
           "check_follower_observation", "observation_batch", "PRETRAINED_DIR"]

_log = logging.getLogger(__name__)


def _find_files(path: Path) -> tuple[Path, Path | None]:
    if path.is_dir():
        model = path / "model.zip"
        if not model.is_file():
            zips = sorted(path.glob("*.zip"))
            if len(zips) != 1:
                raise ValueError(f"directory {str(path)!r} must hold model.zip (or exactly one .zip), "
                                 f"found {[z.name for z in zips]}")
            model = zips[0]
        norm = path / "vecnormalize.pkl"
        return model, norm if norm.is_file() else None
    if not path.is_file() and path.with_suffix(".zip").is_file():
        path = path.with_suffix(".zip")
    if not path.is_file():
        raise ValueError(f"no SB3 model at {str(path)!r} (expected a .zip or a run directory)")
    for norm in (path.with_name(path.stem + "_vecnormalize.pkl"), path.parent / "vecnormalize.pkl"):
        if norm.is_file():
            return path, norm
    return path, None


def read_meta(path: str | Path) -> dict[str, Any]:
    """The ``vfl_meta`` of a saved model (run directory or zip) without building the model;
    ``{}`` for a model trained elsewhere."""
    model_path, _ = _find_files(Path(path))
    try:
        meta = read_data(model_path).get("vfl_meta") or {}
        if isinstance(meta, dict) and ":serialized:" not in meta:
            return dict(meta)
    except Unrecognised:
        pass
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(model_path, load_data=True, device="cpu")
    return dict((data or {}).get("vfl_meta") or {})


def _load_model(path: Path):
    from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3

    try:
        algo = read_meta(path).get("algo")
    except Exception:  # noqa: BLE001 - a damaged zip: each class's load below says what is wrong
        algo = None
    classes = {"ppo": PPO, "sac": SAC, "td3": TD3, "a2c": A2C, "ddpg": DDPG}
    try:  # sb3-contrib's RecurrentPPO (vfl train --algo ppo_lstm), if installed
        from sb3_contrib import RecurrentPPO

        classes["ppo_lstm"] = RecurrentPPO
    except ImportError:
        pass
    if algo is None and "ppo_lstm" in classes and _policy_class_name(path) == "RecurrentActorCriticPolicy":
        algo = "ppo_lstm"  # a RecurrentPPO zip from elsewhere (RL Zoo): PPO.load would take it too
    order = [classes[algo]] if algo in classes else list(classes.values())
    errors = []
    for cls in order:
        try:
            return cls.load(path, device="cpu")
        except Exception as exc:  # noqa: BLE001 - try the next algorithm class
            errors.append(f"{cls.__name__}: {exc}")
    raise ValueError(f"could not load {str(path)!r} as an SB3 model: {'; '.join(errors)}")


def _policy_class_name(path: Path) -> str | None:
    """The name of the policy class a model zip records, or None if it does not read."""
    try:
        ref = policy_class(path)
    except Exception:  # noqa: BLE001 - a damaged zip: the loaders say what is wrong
        return None
    return ref[1] if isinstance(ref, tuple) and len(ref) == 2 else None


def _read_normalizer(path: Path) -> Any:
    """The statistics at ``path`` read without SB3 (:func:`agents.policies.saved.read_normalizer`), or
    through SB3's pickle (:func:`_load_normalizer`, its errors) for anything that reader does not cover."""
    try:
        return read_normalizer(path)
    except Unrecognised as exc:
        _log.debug("normalisation statistics %r: read through SB3's pickle (%s)", str(path), exc)
    return _load_normalizer(path)


def _load_normalizer(path: Path) -> Any:
    """The VecNormalize statistics pickled at ``path``, for inference; ``ValueError`` naming the file if
    it is truncated or not a VecNormalize."""
    try:
        with open(path, "rb") as fh:
            normalizer = pickle.load(fh)
    except Exception as exc:  # noqa: BLE001 - EOFError, UnpicklingError, ...: all say the file is bad
        raise ValueError(f"normalisation statistics {str(path)!r} cannot be read (truncated or not a "
                         f"VecNormalize pickle: {type(exc).__name__}: {exc}); copy the file again from "
                         "the training run") from exc
    if not hasattr(normalizer, "obs_rms") or not hasattr(normalizer, "normalize_obs"):
        raise ValueError(f"normalisation statistics {str(path)!r} hold a {type(normalizer).__name__}, "
                         "not a VecNormalize")
    normalizer.training = False
    normalizer.norm_reward = False
    return normalizer


def follower_observation(env: Any) -> tuple[tuple[int, ...], tuple[str, ...] | None]:
    """The shape and entry names of one follower's observation in ``env`` (any env kind: single,
    vector, PettingZoo or FormationVectorEnv; ``names`` None where the env does not say)."""
    space = getattr(env, "single_observation_space", None)
    if space is None:
        space = env.observation_space
        if callable(space):  # PettingZoo: observation_space(agent)
            space = space(env.possible_agents[0])
    names = getattr(getattr(env, "unwrapped", env), "observation_names", None)
    return tuple(space.shape), (tuple(names) if names is not None else None)


def check_follower_observation(env: Any, loaded: Any, what: str, noun: str = "model") -> None:
    """``ValueError`` unless one follower's observation in ``env`` has the shape (and entry names) that
    ``loaded`` (an :class:`SB3Policy` or an RLlib policy: ``obs_dim``, ``observation_names``, ``meta``,
    ``expects``) was trained on; ``what`` names it in the message (``"model 'x.zip'"``), ``noun`` in its
    advice ("make the env with the model's settings")."""
    shape, names = follower_observation(env)
    ok = shape == (loaded.obs_dim,)
    if ok and loaded.observation_names is not None and names is not None:
        ok = names == loaded.observation_names
    if not ok:
        raise ValueError(
            f"{what} expects {loaded.expects}, but the env gives observations of shape {shape} with "
            f"entries {names}; make the env with the {noun}'s settings (sensing="
            f"{loaded.meta.get('sensing')!r}, leader_velocity={loaded.meta.get('leader_velocity')!r})")


def observation_batch(observation: Any, loaded: Any, what: str) -> tuple[np.ndarray, bool]:
    """``(batch (S, obs_dim) float32, whether observation was one row)``; ``ValueError`` naming
    ``what`` and ``loaded.expects`` for another shape."""
    obs = np.asarray(observation, dtype=np.float32)
    single = obs.ndim == 1
    batch = obs.reshape(1, -1) if single else obs
    if batch.ndim != 2 or batch.shape[1] != loaded.obs_dim:
        raise ValueError(f"{what} expects {loaded.expects}, got an observation of shape "
                         f"{np.shape(observation)}")
    return batch, single


class SB3Policy:
    """A loaded SB3 model, its VecNormalize statistics and its observation history."""

    def __init__(self, model: Any, normalizer: Any | None = None, path: str = "<model>"):
        self._model, self._model_path = model, None
        #: how the actor was read: ``"sb3"`` (from a loaded SB3 model) or ``"files"`` (its zip, no SB3)
        self.loaded_by = "sb3"
        self._setup(getattr(model, "vfl_meta", None) or {}, model.observation_space, model.action_space,
                    normalizer, path)
        #: the numpy pass of deterministic actions, or None (then ``numpy_note`` says why)
        self.actor: NumpyActor | None = None
        self.numpy_note = ""
        try:
            self.actor = NumpyActor.of(model)
        except ValueError as exc:
            self.numpy_note = str(exc)
            warnings.warn(f"model {path!r}: {exc}; its deterministic actions come from torch, whose "
                          "rows may differ in the last bits with the batch size and torch's threads",
                          stacklevel=2)

    @classmethod
    def _of_files(cls, saved: Saved, normalizer: Any | None, model_path: Path) -> SB3Policy:
        """The policy of a model read from its files (:func:`agents.policies.saved.read_saved`); the
        SB3 model is loaded from ``model_path`` only if :attr:`model` is asked for."""
        self = cls.__new__(cls)
        self._model, self._model_path = None, model_path
        self.loaded_by = "files"
        self._setup(saved.meta, saved.observation_space, saved.action_space, normalizer, str(model_path))
        self.actor = NumpyActor(saved.steps, saved.squash, saved.action_space)
        self.numpy_note = ""
        return self

    @property
    def model(self) -> Any:
        """The SB3 model (for a policy read from its files, loaded through SB3 on first use)."""
        if self._model is None:
            self._model = _load_model(self._model_path)
        return self._model

    def _setup(self, meta: dict[str, Any], observation_space: Any, action_space: Any,
               normalizer: Any | None, path: str) -> None:
        self.normalizer = normalizer
        self.path = path
        self.meta = dict(meta)
        self.history_length = int(meta.get("history", 0))
        self.observation_names = tuple(meta["observation_names"]) if "observation_names" in meta else None
        self.model_shape = tuple(observation_space.shape)
        self.features = meta.get("features")
        if self.features is not None and self.observation_names is None:
            raise ValueError(f"model {path!r}: vfl_meta has features={self.features!r} "
                             "but no observation_names")
        frame = (len(feature_names(self.observation_names, self.features))
                 if self.observation_names is not None else None)
        if self.history_length:
            self.obs_dim = len(self.observation_names)
            self.act_dim = int(np.prod(action_space.shape))
            self._history = History(self.history_length, frame, self.act_dim)
            if self._history.dim != self.model_shape[0]:
                raise ValueError(f"model {path!r}: vfl_meta says history {self.history_length} of "
                                 f"{frame} entries + actions ({self._history.dim} inputs), but its "
                                 f"observation space has shape {self.model_shape}")
        else:
            self.obs_dim = self.model_shape[0] if frame is None else len(self.observation_names)
            self._history = None

    @classmethod
    def load(cls, path: str | Path, env: Any | None = None) -> SB3Policy:
        """Load a run directory or model zip; with ``env``, check that it fits (see :meth:`check_env`)."""
        model_path, norm_path = _find_files(Path(path))
        try:
            saved, model = read_saved(model_path), None
            meta = saved.meta
            _log.debug("model %r: the %s actor read from its files (no SB3 load)", str(model_path),
                       saved.kind)
        except Unrecognised as exc:
            _log.debug("model %r: loaded through SB3 (the file reader does not cover it: %s)",
                       str(model_path), exc)
            saved, model = None, _load_model(model_path)
            meta = getattr(model, "vfl_meta", None) or {}
        wanted = meta.get("normalize")
        if wanted and norm_path is None:
            raise ValueError(
                f"model {str(model_path)!r} was trained with observation normalisation and needs "
                f"{wanted!r} next to it ({str(model_path.parent / wanted)!r} or "
                f"{str(model_path.with_name(model_path.stem + '_vecnormalize.pkl'))!r}), which is missing; "
                "without it the model would run on unnormalised observations")
        normalizer = _read_normalizer(norm_path) if norm_path is not None else None
        if saved is not None:
            policy = cls._of_files(saved, normalizer, model_path)
        else:
            policy = cls(model, normalizer, str(model_path))
        if env is not None:
            policy.check_env(env)
        return policy

    @property
    def expects(self) -> str:
        if self.history_length:
            return (f"observations of shape ({self.obs_dim},) with entries {self.observation_names} "
                    f"(history {self.history_length} -> model input {self.model_shape})")
        return f"observations of shape {self.model_shape}"

    def check_env(self, env: Any) -> None:
        """``ValueError`` unless ``env``'s single-follower observation is what the model was trained on."""
        check_follower_observation(env, self, f"model {self.path!r}")

    def _normalize(self, x: np.ndarray) -> np.ndarray:
        if self.normalizer is None or not getattr(self.normalizer, "norm_obs", False):
            return x.astype(np.float32)
        return self.normalizer.normalize_obs(x).astype(np.float32)

    @property
    def lstm_size(self) -> int:
        """The per-row size of a recurrent actor's LSTM state ``(h, c)`` over its layers: its policy
        state holds ``2 * lstm_size`` numbers after the history's (0: not recurrent)."""
        if self.actor is not None:
            return self.actor.lstm_size
        lstm = getattr(self.model.policy, "lstm_actor", None)
        return 0 if lstm is None else int(lstm.hidden_size * lstm.num_layers)

    def _act(self, x: np.ndarray, deterministic: bool, memory: np.ndarray | None = None):
        """The model's actions for its inputs ``x`` (B, model input), normalised here; a recurrent
        actor takes its LSTM state ``memory`` (B, 2 * lstm_size) and gives ``(actions, new memory)``."""
        x = self._normalize(x)
        if memory is None:
            if deterministic and self.actor is not None:
                return self.actor(x)
            action, _ = self.model.predict(x, deterministic=deterministic)
            return action
        if deterministic and self.actor is not None:
            return self.actor.recurrent(x, memory)
        lstm = self.model.policy.lstm_actor  # sb3-contrib's (layers, B, H) states, through torch
        n, layers, size = len(x), lstm.num_layers, lstm.hidden_size
        h, c = (memory[:, k * layers * size:(k + 1) * layers * size].reshape(n, layers, size)
                .transpose(1, 0, 2).astype(np.float32) for k in (0, 1))
        action, (h, c) = self.model.predict(x, state=(h, c), episode_start=np.zeros(n, dtype=bool),
                                            deterministic=deterministic)
        flat = [np.asarray(a, dtype=np.float64).transpose(1, 0, 2).reshape(n, layers * size) for a in (h, c)]
        return action, np.concatenate(flat, axis=1)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs, single = observation_batch(observation, self, f"model {self.path!r}")
        if self.features is not None:
            obs = add_features(obs, self.observation_names, self.features)
        recurrent = self.lstm_size
        if self._history is None and not recurrent:
            action = self._act(obs, deterministic)
            return (action[0] if single else action), state
        n = obs.shape[0]
        h = self._history
        width = 0 if h is None else h.dim + h.act_dim
        # as sb3-contrib: with a state, episode_start None means no row starts; state None, all do
        starts = np.full(n, state is None) if episode_start is None else \
            np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,)).copy()
        value = None
        if state is not None:
            value = np.asarray(state, dtype=np.float64 if recurrent else np.float32)
            wanted = width + 2 * recurrent
            if value.shape not in ((n, wanted),) + (((wanted,),) if single else ()):
                raise ValueError(
                    f"model {self.path!r}: state must have shape ({n}, {wanted}) (history {width} + LSTM "
                    f"2 x {recurrent}), the state its predict returned, got {np.shape(state)}")
            value = value.reshape(n, wanted)
        if h is not None:
            if value is None:
                h.reset(obs)
            else:
                h.value = value[:, : h.dim].astype(np.float32)
                h.push(obs, value[:, h.dim : width].astype(np.float32))
                if starts.any():
                    h.reset(obs, rows=np.flatnonzero(starts))
        x = obs if h is None else h.value
        parts = []
        if recurrent:  # zeros at an episode's start, as RecurrentPPO resets its LSTM
            memory = np.zeros((n, 2 * recurrent)) if value is None else value[:, width:].copy()
            memory[starts] = 0.0
            action, memory = self._act(x, deterministic, memory)
        else:
            action = self._act(x, deterministic)
        if h is not None:
            action = np.clip(np.asarray(action, dtype=np.float32).reshape(n, h.act_dim), -1.0, 1.0)
            parts = [h.value, action]
        new_state = np.concatenate(parts + ([memory] if recurrent else []), axis=1)
        return (action[0] if single else action), new_state


def load_policy(path: str | Path, env: Any | None = None) -> SB3Policy:
    """:meth:`SB3Policy.load`."""
    return SB3Policy.load(path, env)
