"""A saved SB3 model's actor and normaliser read from its files, without SB3 or torch (start-up).

SB3's ``PPO.load`` / ``SAC.load`` builds the whole algorithm (optimizer, critics, torch and its
compiler stack: about 3 s before the first step); a deterministic rollout needs only the actor's
weights.  :func:`read_saved` reads them from the model zip directly: the ``data`` JSON (the policy
class, ``use_sde``, ``policy_kwargs``, the spaces) and the ``policy.pth`` state dict (torch's zip
format: a pickle whose tensors point at raw little-endian storages, read here with numpy), and
gives the steps of :class:`agents.policies.sb3.NumpyActor`, the same arrays
``NumpyActor.of(model)`` takes from the loaded model (so the actions are bit for bit the same).
:func:`read_normalizer` reads ``vecnormalize.pkl`` into :class:`SavedNormalizer`, whose
``normalize_obs`` is VecNormalize's own formula.

Only what is recognised in full is read so: an ``MlpPolicy`` of PPO/A2C (``ActorCriticPolicy``),
SAC (``SACPolicy``) or TD3/DDPG (``TD3Policy``), or sb3-contrib's ``MlpLstmPolicy`` of RecurrentPPO
(``RecurrentActorCriticPolicy``, one LSTM layer) over a 1-D Box with a Box action space, no gSDE,
the default flatten extractor, Linear layers with biases and Tanh or ReLU between them (the state
dict's keys must be exactly that layout), float32/float64 storages; a VecNormalize over a Box.
Anything else raises :class:`Unrecognised` saying what, and the caller loads through SB3 instead
(:meth:`agents.policies.sb3.SB3Policy.load` logs which at debug level: ``VFL_DEBUG=1 vfl ...``).

Like SB3's own loader, this unpickles files the user chose to load; the unpicklers here resolve
only numpy, gymnasium spaces and a few builtins (anything else is :class:`Unrecognised`).
"""

from __future__ import annotations

import base64
import binascii
import io
import json
import pickle
import re
import zipfile
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Unrecognised", "Saved", "SavedNormalizer", "read_saved", "read_data", "read_normalizer",
           "read_state_dict", "policy_class"]


class Unrecognised(Exception):
    """A saved file this module does not read in full (the message says what); load through SB3."""


#: torch's storage classes in a state dict's pickle -> numpy dtype
_STORAGES = {"FloatStorage": np.float32, "DoubleStorage": np.float64}

#: the builtins the pickles of spaces and statistics may name
_BUILTINS = {"float", "int", "bool", "complex", "tuple", "list", "dict", "set", "frozenset", "slice",
             "bytearray", "bytes", "str"}


def _plain_global(module: str, name: str) -> bool:
    return (module == "numpy" or module.startswith("numpy.") or module.startswith("gymnasium.spaces")
            or (module == "builtins" and name in _BUILTINS)
            or (module, name) in {("collections", "OrderedDict"), ("_codecs", "encode"),
                                  ("copyreg", "_reconstructor")})


class _PlainUnpickler(pickle.Unpickler):
    """Resolves numpy, gymnasium.spaces and a few builtins; anything else is :class:`Unrecognised`
    (``classes`` maps further ``(module, name)`` pairs to stand-ins)."""

    classes: dict[tuple[str, str], Any] = {}

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self.classes:
            return self.classes[(module, name)]
        if _plain_global(module, name):
            return super().find_class(module, name)
        raise Unrecognised(f"the pickle names {module}.{name}")


def _unpickle(raw: bytes, unpickler: type[pickle.Unpickler] = _PlainUnpickler) -> Any:
    try:
        return unpickler(io.BytesIO(raw)).load()
    except Unrecognised:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged or foreign pickle: SB3's loader says what
        raise Unrecognised(f"the pickle does not read ({type(exc).__name__}: {exc})") from None


class _GlobalRef(pickle.Unpickler):
    """A pickle that is one global reference (a class pickled by name) -> ``(module, name)``."""

    def find_class(self, module: str, name: str) -> Any:
        return (module, name)


def read_data(path: str | Path) -> dict[str, Any]:
    """The ``data`` JSON of an SB3 model zip as stored (serialised entries left as they are)."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
    except (OSError, KeyError, zipfile.BadZipFile, ValueError) as exc:
        raise Unrecognised(f"its data JSON does not read ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise Unrecognised(f"its data JSON is a {type(data).__name__}, not an object")
    return data


def _serialized(entry: Any, what: str) -> bytes:
    if not isinstance(entry, dict) or ":serialized:" not in entry:
        raise Unrecognised(f"{what} is not a serialised entry")
    try:
        return base64.b64decode(entry[":serialized:"])
    except (binascii.Error, TypeError, ValueError) as exc:
        raise Unrecognised(f"{what} does not decode ({exc})") from None


class _Storage:
    """A storage class named in a state dict's pickle (its dtype)."""

    def __init__(self, name: str):
        self.name = name


def _rebuild_tensor(storage, offset, size, stride, requires_grad=False, hooks=None, *rest):
    if not isinstance(storage, np.ndarray):
        raise Unrecognised("a tensor without a storage")
    size, stride = tuple(int(s) for s in size), tuple(int(s) for s in stride)
    need = int(offset) + sum((n - 1) * s for n, s in zip(size, stride)) + 1 if all(size) else int(offset)
    if need > storage.size:
        raise Unrecognised("a tensor reaches past its storage")
    view = np.lib.stride_tricks.as_strided(storage[int(offset):], shape=size,
                                           strides=tuple(s * storage.itemsize for s in stride))
    return np.array(view)  # a copy, C order


def read_state_dict(raw: bytes) -> dict[str, np.ndarray]:
    """A state dict saved by ``torch.save`` (torch's zip format, the bytes of ``policy.pth``) as numpy
    arrays, without torch; :class:`Unrecognised` for another format, dtype or byte order."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile:
        raise Unrecognised("policy.pth is not in torch's zip format") from None
    with zf:
        names = zf.namelist()
        pickles = [n for n in names if n.endswith("/data.pkl") and n.count("/") == 1]
        if len(pickles) != 1:
            raise Unrecognised(f"policy.pth holds {len(pickles)} data.pkl files")
        root = pickles[0].split("/")[0]
        if f"{root}/byteorder" in names and zf.read(f"{root}/byteorder").strip() != b"little":
            raise Unrecognised("policy.pth is not little-endian")

        def storage(pid: Any) -> np.ndarray:
            if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"
                    and isinstance(pid[1], _Storage) and pid[3] == "cpu"):
                raise Unrecognised(f"policy.pth has a storage {pid!r:.80}")
            dtype = np.dtype(_STORAGES[pid[1].name]).newbyteorder("<")
            try:
                data = zf.read(f"{root}/data/{pid[2]}")
            except KeyError:
                raise Unrecognised(f"policy.pth lacks storage {pid[2]!r}") from None
            if len(data) < int(pid[4]) * dtype.itemsize:
                raise Unrecognised(f"policy.pth's storage {pid[2]!r} is short")
            return np.frombuffer(data, dtype=dtype, count=int(pid[4])).astype(dtype.newbyteorder("="))

        class Tensors(pickle.Unpickler):
            def find_class(self, module: str, name: str) -> Any:
                if (module, name) == ("collections", "OrderedDict"):
                    return OrderedDict
                if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
                    return _rebuild_tensor
                if module == "torch" and name in _STORAGES:
                    return _Storage(name)
                raise Unrecognised(f"policy.pth names {module}.{name}")

            def persistent_load(self, pid: Any) -> Any:
                return storage(pid)

        state = _unpickle(zf.read(pickles[0]), Tensors)
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, np.ndarray)
                                              for k, v in state.items()):
        raise Unrecognised("policy.pth is not a state dict of tensors")
    return dict(state)


#: policy classes read here -> their default activation (SB3's) and kind
_POLICIES = {("stable_baselines3.common.policies", "ActorCriticPolicy"): ("tanh", "actor-critic"),
             ("stable_baselines3.sac.policies", "SACPolicy"): ("relu", "sac"),
             ("stable_baselines3.td3.policies", "TD3Policy"): ("relu", "td3"),
             ("sb3_contrib.common.recurrent.policies", "RecurrentActorCriticPolicy"): ("tanh", "recurrent")}

_ACTIVATIONS = {"<class 'torch.nn.modules.activation.Tanh'>": "tanh",
                "<class 'torch.nn.modules.activation.ReLU'>": "relu"}

#: policy_kwargs that do not change the deterministic actor of an MlpPolicy without gSDE
_INERT_KWARGS = {"net_arch", "activation_fn", "log_std_init", "ortho_init", "optimizer_class",
                 "optimizer_kwargs", "n_critics", "share_features_extractor", "normalize_images",
                 "use_expln", "clip_mean", "full_std"}
#: a recurrent policy's further policy_kwargs that keep its actor one LSTM layer then the MLP
_RECURRENT_KWARGS = {"lstm_hidden_size", "enable_critic_lstm", "shared_lstm", "n_lstm_layers"}

#: state-dict keys besides the actor's, per kind (critics, value head, log std)
_OTHER_KEYS = {"actor-critic": re.compile(r"log_std|mlp_extractor\.value_net\.\d+\.(weight|bias)|"
                                          r"value_net\.(weight|bias)"),
               "sac": re.compile(r"actor\.log_std\.(weight|bias)|"
                                 r"critic(_target)?\.qf\d+\.\d+\.(weight|bias)"),
               "td3": re.compile(r"actor_target\.mu\.\d+\.(weight|bias)|"
                                 r"critic(_target)?\.qf\d+\.\d+\.(weight|bias)"),
               "recurrent": re.compile(r"log_std|mlp_extractor\.value_net\.\d+\.(weight|bias)|"
                                       r"value_net\.(weight|bias)|lstm_critic\.(weight|bias)_(ih|hh)_l0|"
                                       r"critic\.(weight|bias)")}


@dataclass(frozen=True)
class Saved:
    """What :func:`read_saved` read: the ``vfl_meta``, the spaces, the actor's numpy steps (as
    :class:`agents.policies.sb3.NumpyActor` takes them) and whether SB3 squashes its output."""

    meta: dict[str, Any]
    observation_space: Any
    action_space: Any
    steps: list[tuple[str, Any]]
    squash: bool
    kind: str


def _chain(state: dict[str, np.ndarray], prefix: str, activation: str, what: str) -> tuple[list, set[str]]:
    """The Linear layers ``{prefix}0``, ``{prefix}2``, ... of a create_mlp Sequential (an activation
    after each), as numpy steps, and the keys used."""
    layer = re.compile(re.escape(prefix) + r"(\d+)\.weight")
    indices = sorted(int(m.group(1)) for k in state if (m := layer.fullmatch(k)))
    if indices != list(range(0, 2 * len(indices), 2)):
        raise Unrecognised(f"{what} has layers {indices} (a Linear every second module expected)")
    steps, used = [], set()
    for i in indices:
        steps += [_linear(state, f"{prefix}{i}", what), (activation, None)]
        used |= {f"{prefix}{i}.weight", f"{prefix}{i}.bias"}
    return steps, used


def _linear(state: dict[str, np.ndarray], name: str, what: str) -> tuple[str, Any]:
    weight, bias = state.get(f"{name}.weight"), state.get(f"{name}.bias")
    if weight is None or bias is None or weight.ndim != 2 or bias.shape != weight.shape[:1]:
        raise Unrecognised(f"{what}: {name} is not a Linear layer with a bias")
    # as NumpyActor.of: float64, the weight transposed and contiguous
    return ("linear", (np.ascontiguousarray(weight.astype(np.float64).T), bias.astype(np.float64)))


def _lstm(state: dict[str, np.ndarray]) -> tuple[str, Any]:
    """RecurrentPPO's ``lstm_actor`` (one layer) as :class:`agents.policies.sb3.NumpyActor`'s step."""
    names = [f"lstm_actor.{w}_{g}_l0" for w in ("weight", "bias") for g in ("ih", "hh")]
    w_ih, w_hh, b_ih, b_hh = (state.get(n) for n in names)
    if any(a is None for a in (w_ih, w_hh, b_ih, b_hh)):
        raise Unrecognised("lstm_actor is not one LSTM layer with biases")
    if (w_hh.ndim != 2 or w_hh.shape[0] != 4 * w_hh.shape[1] or w_ih.ndim != 2
            or w_ih.shape[0] != w_hh.shape[0] or not b_ih.shape == b_hh.shape == w_hh.shape[:1]):
        raise Unrecognised("lstm_actor is not one LSTM layer with biases")
    # as NumpyActor.of: float64, the weights transposed and contiguous, the two biases summed
    return ("lstm", (np.ascontiguousarray(w_ih.astype(np.float64).T),
                     np.ascontiguousarray(w_hh.astype(np.float64).T),
                     b_ih.astype(np.float64) + b_hh.astype(np.float64)))


def _actor(kind: str, state: dict[str, np.ndarray], activation: str) -> tuple[list, set[str]]:
    if kind == "recurrent":  # RecurrentPPO: lstm_actor, then as PPO
        steps, used = _actor("actor-critic", state, activation)
        return [_lstm(state)] + steps, used | {f"lstm_actor.{w}_{g}_l0" for w in ("weight", "bias")
                                                for g in ("ih", "hh")}
    if kind == "actor-critic":  # PPO, A2C: policy_net, then action_net (the Gaussian's mean)
        steps, used = _chain(state, "mlp_extractor.policy_net.", activation, "mlp_extractor.policy_net")
        return steps + [_linear(state, "action_net", "action_net")], used | {"action_net.weight",
                                                                               "action_net.bias"}
    if kind == "sac":  # latent_pi, mu, then the tanh of the squashed Gaussian
        steps, used = _chain(state, "actor.latent_pi.", activation, "actor.latent_pi")
        return (steps + [_linear(state, "actor.mu", "actor.mu"), ("tanh", None)],
                used | {"actor.mu.weight", "actor.mu.bias"})
    steps, used = _chain(state, "actor.mu.", activation, "actor.mu")  # TD3: mu = create_mlp + Tanh
    if not steps:
        raise Unrecognised("actor.mu has no layers")
    return steps[:-1] + [("tanh", None)], used


def _space(entry: Any, what: str) -> Any:
    from gymnasium import spaces

    space = _unpickle(_serialized(entry, what))
    if type(space) is not spaces.Box:
        raise Unrecognised(f"{what} is a {type(space).__name__}, not a Box")
    return space


def policy_class(path: str | Path) -> Any:
    """``(module, name)`` of the policy class the model zip at ``path`` records (not imported);
    :class:`Unrecognised` if it does not read."""
    return _unpickle(_serialized(read_data(path).get("policy_class"), "policy_class"), _GlobalRef)


def read_saved(path: str | Path) -> Saved:
    """The deterministic actor of the SB3 model zip at ``path``, read without SB3 or torch;
    :class:`Unrecognised` (saying what) for anything not covered (module docstring)."""
    data = read_data(path)
    ref = _unpickle(_serialized(data.get("policy_class"), "policy_class"), _GlobalRef)
    if not isinstance(ref, tuple) or ref not in _POLICIES:
        raise Unrecognised(f"the policy class is {ref!r:.120} (read here: "
                           f"{', '.join(n for _, n in _POLICIES)})")
    default_activation, kind = _POLICIES[ref]
    if data.get("use_sde", False):
        raise Unrecognised("the model uses gSDE")
    kwargs = data.get("policy_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise Unrecognised(f"policy_kwargs is a {type(kwargs).__name__}")
    kwargs = {k: v for k, v in kwargs.items() if k not in (":type:", ":serialized:")}
    if kwargs.pop("use_sde", False) is not False:  # SAC keeps use_sde in its policy_kwargs too
        raise Unrecognised("the policy uses gSDE")
    known = _INERT_KWARGS | (_RECURRENT_KWARGS if kind == "recurrent" else set())
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise Unrecognised(f"policy_kwargs has {unknown} (read here: {sorted(known)})")
    if int(kwargs.get("n_lstm_layers", 1)) != 1:
        raise Unrecognised(f"the LSTM has {kwargs['n_lstm_layers']} layers (one read here)")
    activation = default_activation
    if "activation_fn" in kwargs:
        activation = _ACTIVATIONS.get(kwargs["activation_fn"])
        if activation is None:
            raise Unrecognised(f"the activation is {kwargs['activation_fn']!r} (read here: Tanh, ReLU)")
    observation_space = _space(data.get("observation_space"), "the observation space")
    action_space = _space(data.get("action_space"), "the action space")
    if len(observation_space.shape) != 1 or len(action_space.shape) != 1:
        raise Unrecognised(f"the spaces have shapes {observation_space.shape} and {action_space.shape} "
                           "(1-D read here)")
    try:
        with zipfile.ZipFile(path) as zf:
            raw = zf.read("policy.pth")
    except (OSError, KeyError, zipfile.BadZipFile) as exc:
        raise Unrecognised(f"policy.pth does not read ({type(exc).__name__}: {exc})") from None
    state = read_state_dict(raw)
    steps, used = _actor(kind, state, activation)
    others = sorted(k for k in set(state) - used if not _OTHER_KEYS[kind].fullmatch(k))
    if others:
        raise Unrecognised(f"the state dict has {others[:5]} (not an MlpPolicy's)")
    # a Linear's (in, out); an LSTM's w_ih.T (D, 4H) and w_hh.T (H, 4H): in D, out H
    sizes = [arg[0].shape if step == "linear" else (arg[0].shape[0], arg[1].shape[0])
             for step, arg in steps if step in ("linear", "lstm")]
    if (sizes[0][0] != observation_space.shape[0] or sizes[-1][1] != action_space.shape[0]
            or any(a[1] != b[0] for a, b in zip(sizes, sizes[1:]))):
        raise Unrecognised(f"the layer shapes {sizes} do not chain from {observation_space.shape} "
                           f"to {action_space.shape}")
    meta = data.get("vfl_meta") or {}
    if not isinstance(meta, dict) or ":serialized:" in meta:
        raise Unrecognised("vfl_meta is not plain JSON")
    return Saved(dict(meta), observation_space, action_space, steps,
                 kind not in ("actor-critic", "recurrent"), kind)


class _RunningMeanStd:
    """The pickled state of SB3's RunningMeanStd (``mean``, ``var``, ``count``)."""

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)


class SavedNormalizer:
    """The pickled state of SB3's VecNormalize for inference (``obs_rms``, ``clip_obs``, ``epsilon``,
    ``norm_obs``, ...: every attribute it pickled), with its ``normalize_obs``."""

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.venv = None

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """VecNormalize.normalize_obs over a Box (SB3 2.x): the same operations in the same order."""
        if not self.norm_obs:
            return np.array(obs, copy=True)
        rms = self.obs_rms
        return np.clip((obs - rms.mean) / np.sqrt(rms.var + self.epsilon), -self.clip_obs,
                       self.clip_obs).astype(np.float32)


class _NormalizerUnpickler(_PlainUnpickler):
    classes = {("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"): SavedNormalizer,
               ("stable_baselines3.common.running_mean_std", "RunningMeanStd"): _RunningMeanStd}


def read_normalizer(path: str | Path) -> SavedNormalizer:
    """The VecNormalize statistics pickled at ``path``, for inference, without SB3;
    :class:`Unrecognised` for anything but a VecNormalize over a Box."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise Unrecognised(f"it does not read ({exc})") from None
    normalizer = _unpickle(raw, _NormalizerUnpickler)
    if not isinstance(normalizer, SavedNormalizer):
        raise Unrecognised(f"it holds a {type(normalizer).__name__}")
    rms = getattr(normalizer, "obs_rms", None)
    if not isinstance(rms, _RunningMeanStd) or not all(
            isinstance(getattr(rms, a, None), np.ndarray) for a in ("mean", "var")):
        raise Unrecognised("its obs_rms is not one RunningMeanStd (a Dict observation?)")
    for name in ("norm_obs", "clip_obs", "epsilon"):
        if not hasattr(normalizer, name):
            raise Unrecognised(f"it has no {name}")
    normalizer.training = False
    normalizer.norm_reward = False
    return normalizer
