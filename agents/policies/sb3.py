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
``evaluate_policy`` does for recurrent policies.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.features import add_features, feature_names
from agents.policies.history import History

__all__ = ["SB3Policy", "load_policy", "read_meta", "follower_observation", "check_follower_observation",
           "observation_batch", "PRETRAINED_DIR"]

#: the shipped follower
PRETRAINED_DIR = Path(__file__).parents[1] / "pretrained"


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
    from stable_baselines3.common.save_util import load_from_zip_file

    model_path, _ = _find_files(Path(path))
    data, _, _ = load_from_zip_file(model_path, load_data=True, device="cpu")
    return dict((data or {}).get("vfl_meta") or {})


def _load_model(path: Path):
    from stable_baselines3 import A2C, DDPG, PPO, SAC, TD3
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, load_data=True, device="cpu")
    algo = (data or {}).get("vfl_meta", {}).get("algo")
    classes = {"ppo": PPO, "sac": SAC, "td3": TD3, "a2c": A2C, "ddpg": DDPG}
    order = [classes[algo]] if algo in classes else list(classes.values())
    errors = []
    for cls in order:
        try:
            return cls.load(path, device="cpu")
        except Exception as exc:  # noqa: BLE001 - try the next algorithm class
            errors.append(f"{cls.__name__}: {exc}")
    raise ValueError(f"could not load {str(path)!r} as an SB3 model: {'; '.join(errors)}")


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
        self.model = model
        self.normalizer = normalizer
        self.path = path
        meta = getattr(model, "vfl_meta", None) or {}
        self.meta = dict(meta)
        self.history_length = int(meta.get("history", 0))
        self.observation_names = tuple(meta["observation_names"]) if "observation_names" in meta else None
        self.model_shape = tuple(model.observation_space.shape)
        self.features = meta.get("features")
        if self.features is not None and self.observation_names is None:
            raise ValueError(f"model {path!r}: vfl_meta has features={self.features!r} "
                             "but no observation_names")
        frame = (len(feature_names(self.observation_names, self.features))
                 if self.observation_names is not None else None)
        if self.history_length:
            self.obs_dim = len(self.observation_names)
            self.act_dim = int(np.prod(model.action_space.shape))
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
        model = _load_model(model_path)
        wanted = (getattr(model, "vfl_meta", None) or {}).get("normalize")
        if wanted and norm_path is None:
            raise ValueError(
                f"model {str(model_path)!r} was trained with observation normalisation and needs "
                f"{wanted!r} next to it ({str(model_path.parent / wanted)!r} or "
                f"{str(model_path.with_name(model_path.stem + '_vecnormalize.pkl'))!r}), which is missing; "
                "without it the model would run on unnormalised observations")
        normalizer = _load_normalizer(norm_path) if norm_path is not None else None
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

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs, single = observation_batch(observation, self, f"model {self.path!r}")
        if self.features is not None:
            obs = add_features(obs, self.observation_names, self.features)
        if self._history is None:
            action, _ = self.model.predict(self._normalize(obs), deterministic=deterministic)
            return (action[0] if single else action), state
        n = obs.shape[0]
        h = self._history
        starts = np.ones(n, dtype=bool) if episode_start is None else \
            np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,)).copy()
        if state is None:
            h.reset(obs)
        else:
            value = np.asarray(state, dtype=np.float32).reshape(n, h.dim + h.act_dim)
            h.value = value[:, : h.dim].copy()
            last_action = value[:, h.dim :]
            h.push(obs, last_action)
            if starts.any():
                h.reset(obs, rows=np.flatnonzero(starts))
        action, _ = self.model.predict(self._normalize(h.value), deterministic=deterministic)
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(n, h.act_dim), -1.0, 1.0)
        new_state = np.concatenate([h.value, action], axis=1)
        return (action[0] if single else action), new_state


def load_policy(path: str | Path, env: Any | None = None) -> SB3Policy:
    """:meth:`SB3Policy.load`."""
    return SB3Policy.load(path, env)
