"""Specs a user writes on the command line or in Python: policies, maneuvers, and the policy protocol.

Every command that takes a policy builds it with :func:`agents.policies.registry.make_policy`, which reads a
spec with :func:`parse_spec` and wraps what it builds in :class:`CheckedPolicy` (the protocol
check below).  Every command that takes a maneuver reads it with :func:`resolve_maneuver`.  The
user-facing page is ``docs/policies.md``.

Spec forms (each optionally ``NAME=SPEC``: ``NAME`` is the label in tables, plots and JSON):

=============================  ===================================================================
``observer-tuned``             a built-in name (:data:`agents.policies.registry.POLICY_SPECS`)
``sb3:PATH``, ``rllib:PATH``   a saved model (prefixes :data:`RESERVED_PREFIXES` are reserved)
``NAME=sb3:GLOB``              a set of training runs (``vfl evaluate``; :mod:`agents.policies.runsets`)
``module:factory``             ``factory`` from an importable module, or from ``module.py`` / a
                               package ``module/`` in the current folder
``path/to/file.py:factory``    ``factory`` from that file (relative to the current folder)
=============================  ===================================================================

A policy factory takes the env and returns a policy (or a plain callable ``obs -> actions``).  A
maneuver attribute is a callable ``t -> (v, w)`` (``t`` a float in seconds), a
:class:`vfl_env.sim.maneuvers.Maneuver` or a Maneuver subclass (built without arguments).

The policy protocol (SB3's ``predict``): ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (actions, state)``, ``observation`` a float32 batch ``(S, D)``, ``actions``
``(S, 2)`` normalised to ``[-1, 1]``.  :class:`CheckedPolicy` hands the policy a batch even when
its caller has one observation ``(D,)`` (and returns ``(2,)`` then), and raises ``ValueError``
naming the policy for actions of another shape or non-finite ones.  Finite actions outside
``[-1, 1]`` are clipped, as the envs do (the actuators saturate).

>>> parse_spec("mine=./my_follower.py:make")
Spec(name='mine', spec='./my_follower.py:make')
>>> parse_spec("sb3:runs/a=b")
Spec(name='sb3:runs/a=b', spec='sb3:runs/a=b')
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

__all__ = ["Spec", "parse_spec", "check_names", "RESERVED_PREFIXES", "load_attribute", "is_user_spec",
           "CheckedPolicy", "FunctionPolicy", "checked_policy", "resolve_maneuver"]

#: prefixes that name a saved model, never a module
RESERVED_PREFIXES = ("sb3", "rllib")

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")


class Spec(NamedTuple):
    """A spec and its label (the alias, or the spec itself)."""

    name: str
    spec: str


def parse_spec(text: str, *, what: str = "policy") -> Spec:
    """``NAME=SPEC`` or ``SPEC`` -> :class:`Spec`; ``NAME`` is letters, digits, ``_``, ``-``, ``.``
    (an ``=`` after a ``:`` or a ``/`` is part of a path, not an alias)."""
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{what} spec must be a non-empty string, got {text!r}")
    text = text.strip()
    name, sep, rest = text.partition("=")
    if sep and _NAME.fullmatch(name):
        if not rest.strip():
            raise ValueError(f"{what} spec {text!r}: nothing after {name + '='!r}; write NAME=SPEC, "
                             "e.g. mine=./my_follower.py:make")
        return Spec(name, rest.strip())
    return Spec(text, text)


def check_names(names: Iterable[str], *, what: str = "policy") -> None:
    """Refuse two entries with one label (they would share a row in every table)."""
    seen: dict[str, int] = {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
    twice = [n for n, k in seen.items() if k > 1]
    if twice:
        raise ValueError(f"{what} names must be distinct, got {twice} more than once; give each its "
                         f"own alias (NAME=SPEC)")


def is_user_spec(spec: str) -> bool:
    """Whether ``spec`` is ``module:attr`` or ``file.py:attr`` (not ``sb3:``/``rllib:``)."""
    source, sep, attr = spec.rpartition(":")
    return bool(sep and source and source.split(":")[0] not in RESERVED_PREFIXES)


# ----------------------------------------------------------------------------- user code
def _is_file(source: str) -> bool:
    return source.endswith(".py") or "/" in source or "\\" in source


def _import_file(source: str, spec: str, what: str) -> Any:
    path = Path(source).expanduser()
    full = path.resolve()
    if not full.is_file():
        raise ValueError(f"{what} spec {spec!r}: no file {source!r} (looked for {full})")
    digest = hashlib.sha1(str(full).encode()).hexdigest()[:10]
    key = f"_vfl_user_{re.sub(r'[^0-9A-Za-z_]', '_', full.stem)}_{digest}"
    if key in sys.modules:
        return sys.modules[key]
    module_spec = importlib.util.spec_from_file_location(key, full)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[key] = module  # dataclasses and pickle look the module up by name
    sys.path.insert(0, str(full.parent))  # its own imports of files beside it
    try:
        module_spec.loader.exec_module(module)
    except BaseException as exc:
        del sys.modules[key]
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise ValueError(f"{what} spec {spec!r}: importing {source!r} failed: "
                         f"{type(exc).__name__}: {exc}") from exc
    finally:
        sys.path.remove(str(full.parent))
    return module


def _import_module(source: str, spec: str, what: str) -> Any:
    if not all(part.isidentifier() for part in source.split(".")):
        raise ValueError(f"{what} spec {spec!r}: {source!r} is neither a module name nor a .py file; write "
                         "module:attr or path/to/file.py:attr")
    try:
        return importlib.import_module(source)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (source == exc.name or source.startswith(exc.name + ".")):
            raise ValueError(f"{what} spec {spec!r}: importing module {source!r} failed: {exc}") from exc
    except Exception as exc:
        raise ValueError(f"{what} spec {spec!r}: importing module {source!r} failed: "
                         f"{type(exc).__name__}: {exc}") from exc
    # not on sys.path: the current folder (the `vfl` console script does not put it there)
    cwd = str(Path.cwd())
    rel = Path(*source.split("."))
    if not ((Path(cwd) / rel.with_suffix(".py")).is_file() or (Path(cwd) / rel / "__init__.py").is_file()):
        raise ValueError(f"{what} spec {spec!r}: no module {source!r} on sys.path or in the current "
                         f"folder {cwd} (looked for {rel.with_suffix('.py')} and {rel / '__init__.py'})")
    sys.path.insert(0, cwd)
    try:
        return importlib.import_module(source)
    except Exception as exc:
        raise ValueError(f"{what} spec {spec!r}: importing module {source!r} from {cwd} failed: "
                         f"{type(exc).__name__}: {exc}") from exc
    finally:
        sys.path.remove(cwd)


def load_attribute(spec: str, *, what: str = "policy") -> Any:
    """The object ``attr`` of ``module:attr`` or ``path/to/file.py:attr`` (see the module docstring).

    Raises ``ValueError`` saying what was looked for and where.
    """
    source, sep, attr = spec.rpartition(":")
    if not sep or not source or not attr:
        raise ValueError(f"{what} spec {spec!r} must be module:attr or path/to/file.py:attr")
    if source.split(":")[0] in RESERVED_PREFIXES:
        raise ValueError(f"{what} spec {spec!r}: the prefixes {list(RESERVED_PREFIXES)} name saved "
                         "models, not modules")
    is_file = _is_file(source)
    module = _import_file(source, spec, what) if is_file else _import_module(source, spec, what)
    try:
        return getattr(module, attr)
    except AttributeError:
        where = f"file {source!r}" if is_file else f"module {source!r} ({getattr(module, '__file__', '?')})"
        public = sorted(n for n, v in vars(module).items() if callable(v) and not n.startswith("_"))
        raise ValueError(f"{what} spec {spec!r}: {where} has no attribute {attr!r} "
                         f"(its callables: {public})") from None


# ----------------------------------------------------------------------------- the policy protocol
class FunctionPolicy:
    """A plain callable ``obs (S, D) -> actions (S, 2)`` as a policy (``state`` passes through)."""

    def __init__(self, fn: Callable[[np.ndarray], Any]):
        self.fn = fn

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        return self.fn(observation), state

    def __repr__(self) -> str:
        return f"FunctionPolicy({getattr(self.fn, '__name__', self.fn)!r})"


class CheckedPolicy:
    """``policy`` behind the protocol check: batches in, ``(S, 2)`` finite actions out (clipped to
    ``[-1, 1]``), else ``ValueError`` naming the policy.  Other attributes are the policy's."""

    def __init__(self, policy: Any, name: str):
        if isinstance(policy, CheckedPolicy):
            policy = policy.policy
        if not callable(getattr(policy, "predict", None)):
            raise ValueError(f"policy {name!r} ({type(policy).__name__}) has no predict(observation, "
                             "state, episode_start, deterministic) method")
        self.policy = policy
        self.name = name

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__") or attr in ("policy", "name"):
            raise AttributeError(attr)
        return getattr(self.policy, attr)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if isinstance(observation, dict):  # PettingZoo's {agent: obs}: the policy keeps its own form
            actions, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                                 deterministic=deterministic)
            if not isinstance(actions, dict) or set(actions) != set(observation):
                raise ValueError(f"policy {self.name!r} returned {type(actions).__name__} for a dict of "
                                 f"observations {sorted(observation)}; expected a dict with those keys")
            return {k: self._check(actions[k], np.shape(observation[k])) for k in observation}, state
        obs = np.asarray(observation)  # as the caller has it (the envs: float32)
        single = obs.ndim == 1
        batch = obs[None] if single else obs.reshape(-1, obs.shape[-1]) if obs.ndim > 2 else obs
        start = episode_start
        if start is not None:
            start = np.broadcast_to(np.asarray(start, dtype=bool).reshape(-1), (batch.shape[0],))
        answer = self.policy.predict(batch, state=state, episode_start=start, deterministic=deterministic)
        if not (isinstance(answer, tuple) and len(answer) == 2):
            raise ValueError(f"policy {self.name!r}: predict must return a pair (actions, state), as "
                             f"Stable-Baselines3's does, got {type(answer).__name__}"
                             f"{' of shape ' + str(np.shape(answer)) if hasattr(answer, 'shape') else ''}; "
                             "return (actions, state) (state: None, or what the next call needs)")
        actions, state = answer
        out = self._check(actions, batch.shape)
        return out.reshape(obs.shape[:-1] + (2,)), state

    def _check(self, actions: Any, obs_shape: tuple[int, ...]) -> np.ndarray:
        expected = tuple(obs_shape[:-1]) + (2,)
        try:
            a = np.asarray(actions)
            if a.dtype.kind not in "fc":
                a = a.astype(np.float32)
            if a.dtype.kind == "c":
                raise TypeError("complex actions")
        except (TypeError, ValueError) as exc:
            raise ValueError(f"policy {self.name!r} returned {type(actions).__name__} {actions!r}, not "
                             f"numbers; expected actions of shape {expected}") from exc
        if a.shape != expected:
            raise ValueError(f"policy {self.name!r} returned actions of shape {a.shape} for observations "
                             f"of shape {tuple(obs_shape)}; expected {expected} (one row (v, w) in "
                             "[-1, 1] per observation row)")
        if not np.all(np.isfinite(a)):
            rows = sorted({int(i) for i in np.argwhere(~np.isfinite(a))[:, 0]}) if a.ndim > 1 else [0]
            raise ValueError(f"policy {self.name!r} returned non-finite actions (NaN or inf) in rows "
                             f"{rows} of {a.shape}")
        return np.clip(a, -1.0, 1.0)

    def __repr__(self) -> str:
        return f"CheckedPolicy({self.name!r}, {self.policy!r})"


def checked_policy(obj: Any, name: str) -> CheckedPolicy:
    """``obj`` (a policy, or a plain callable ``obs -> actions``) behind :class:`CheckedPolicy`."""
    if not callable(getattr(obj, "predict", None)):
        if callable(obj) and not isinstance(obj, type):
            obj = FunctionPolicy(obj)
        else:
            kind = type(obj).__name__
            got = "None" if obj is None else f"{'an' if kind[0].lower() in 'aeiou' else 'a'} {kind}"
            raise ValueError(f"policy {name!r}: the factory returned {got}, which has no "
                             "predict(observation, state, episode_start, deterministic) method and is "
                             "not a callable obs -> actions")
    return CheckedPolicy(obj, name)


# ----------------------------------------------------------------------------- maneuvers
def _check_maneuver(name: str, obj: Any, spec: Any) -> Any:
    from vfl_env.sim.maneuvers import Maneuver, make_maneuver

    if isinstance(obj, type) and issubclass(obj, Maneuver):
        try:
            obj = obj()
        except Exception as exc:
            raise ValueError(f"maneuver {spec!r}: {obj.__name__}() failed: "
                             f"{type(exc).__name__}: {exc}") from exc
    if not (isinstance(obj, (str, Maneuver)) or callable(obj)):
        raise ValueError(f"maneuver {spec!r} is {type(obj).__name__} {obj!r}; a maneuver is a name, a "
                         "Maneuver or a callable t -> (v, w)")
    try:
        make_maneuver(obj)  # a callable is called at t = 0: a wrong one fails here, before the run
    except ValueError as exc:
        raise ValueError(f"maneuver {spec!r}: {exc}") from exc
    return obj


def resolve_maneuver(spec: Any) -> tuple[str, Any]:
    """``(name, maneuver)`` from a name, ``module:fn``, ``file.py:fn`` (either as ``NAME=...``), a
    Maneuver, a callable ``t -> (v, w)`` or a ``(name, maneuver)`` pair; checked before any run."""
    from vfl_env.sim.maneuvers import MANEUVERS

    if isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], str):
        return spec[0], _check_maneuver(spec[0], spec[1], spec)
    if isinstance(spec, str):
        name, text = parse_spec(spec, what="maneuver")
        if text in MANEUVERS:
            return name, text
        if is_user_spec(text):
            attr = text.rpartition(":")[2]
            obj = load_attribute(text, what="maneuver")
            return (attr if name == text else name), _check_maneuver(name, obj, spec)
        raise ValueError(f"maneuver must be one of {sorted(MANEUVERS)}, module:fn or path/to/file.py:fn, "
                         f"got {spec!r}")
    if callable(spec) or hasattr(spec, "velocity"):
        name = getattr(spec, "__name__", None) or type(spec).__name__
        return name, _check_maneuver(name, spec, spec)
    raise ValueError(f"maneuver must be a name, module:fn, file.py:fn, a Maneuver or a callable "
                     f"t -> (v, w), got {spec!r}")
