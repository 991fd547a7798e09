"""Policy specs for the command line: ``make_policy(spec, env)`` -> an object with SB3's ``predict``.

Specs (see :data:`POLICY_SPECS`):

- ``random``: uniform random actions (a sanity floor);
- ``fl-full``, ``fl-speed``, ``fl-none``: controller 1 (:class:`baselines.FeedbackLinearizationPolicy`)
  with full leader-velocity feed-forward (needs ``leader_velocity="known"``), the nominal speed only
  (the paper's Sec. V), or none (the leader-to-formation-stable variant);
- ``observer``: controller 2 (:class:`baselines.ObserverLinearPolicy`);
- ``observer-tuned``, ``fl-tuned``: controller 2 and controller 1 (nominal-speed or no feed-forward, no
  leader velocity) with the settings ``vfl tune`` chose on the training distribution, read from
  ``agents/pretrained/observer-tuned.json`` and ``agents/pretrained/fl-tuned.json``;
- ``observer-comp``, ``fl-comp``: the same tuned controllers told the env's nominal reality gap
  (``from_env(env, compensate=True)``: they read ``latency_steps``, ``actuator_tau`` and ``accel_max``
  from the env config and compensate them, ``docs/baselines.md`` "Under the reality gap"); on an env
  without the gap they are ``observer-tuned`` and ``fl-tuned`` bit for bit;
- ``pretrained``: the shipped learned follower in ``agents/pretrained/`` (see its MODEL_CARD.md);
- ``sb3:PATH``: a Stable-Baselines3 model saved by ``vfl train`` (run directory or ``.zip``), or any
  SB3 model whose observation matches the env (:class:`agents.policies.sb3.SB3Policy`);
- ``rllib:PATH``: an RLlib checkpoint of ``vfl train --backend rllib`` (run directory or checkpoint
  directory; :class:`agents.policies.rllib.RLlibPolicy`, needs the ``rllib`` extra);
- ``module:factory``, ``path/to/file.py:factory``: your own, ``factory(env)`` returns a policy (an
  object with ``predict``, or a callable ``obs -> actions``); resolved from the current folder too
  (:mod:`agents.policies.specs`, ``docs/policies.md``).

Each spec may carry an alias, ``NAME=SPEC``.  Whatever :func:`make_policy` builds is wrapped in
:class:`agents.policies.specs.CheckedPolicy`, which checks every ``predict`` against the protocol.

To add a spec, add a builder ``env -> policy`` to :data:`_BUILDERS` and a line to
:data:`POLICY_SPECS`; a spec with an argument (such as ``sb3:PATH``) goes in :data:`_PREFIXES`
as ``prefix -> (argument, env) -> policy``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from agents.policies.specs import CheckedPolicy, checked_policy, is_user_spec, load_attribute, parse_spec
from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy

__all__ = ["make_policy", "POLICY_SPECS", "ENV_REQUIREMENTS", "OBSERVATION_KEYWORDS", "RandomPolicy",
           "policy_env_keywords", "factory_env_keywords", "build_from_factory"]


class RandomPolicy:
    """Uniform random normalised actions (a sanity floor for benchmarks), seeded."""

    def __init__(self, seed: int | None = 0):
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation)
        shape = obs.shape[:-1] + (2,)
        return self.rng.uniform(-1, 1, shape).astype(np.float32), state


POLICY_SPECS: dict[str, str] = {
    "random": "uniform random actions",
    "fl-full": "controller 1, feedback linearisation with the leader's (v, w) fed forward "
               "(needs leader_velocity='known')",
    "fl-speed": "controller 1, feedback linearisation with only the nominal leader speed fed forward",
    "fl-none": "controller 1, feedback linearisation without feed-forward (leader-to-formation stable)",
    "observer": "controller 2, LQR state feedback on a Kalman observer (image position; phi when "
                "measured)",
    "observer-tuned": "controller 2 with the settings vfl tune chose on the training distribution "
                      "(agents/pretrained/observer-tuned.json)",
    "fl-tuned": "controller 1 with the settings vfl tune chose on the training distribution "
                "(agents/pretrained/fl-tuned.json; no leader velocity)",
    "observer-comp": "controller 2 told the env's nominal latency_steps, actuator_tau and accel_max "
                     "(compensate=True: forward prediction over the delay, the lag in the LQR design), with "
                     "the settings vfl tune --compensate chose on the training distribution with the reality "
                     "gap drawn (agents/pretrained/observer-comp-tuned.json)",
    "fl-comp": "controller 1 told the env's nominal latency_steps, actuator_tau and accel_max "
               "(compensate=True: forward prediction over the delay, the lag inverted), with the settings "
               "vfl tune --compensate chose on the training distribution with the reality gap drawn "
               "(agents/pretrained/fl-comp-tuned.json)",
    "pretrained": "the shipped learned follower (agents/pretrained, vision only; the best of the "
                  "pretrained-ALGO followers on the training-side validation set)",
    "pretrained-ppo": "the shipped PPO follower (agents/pretrained/ppo: the median training seed of its "
                      "recipe)",
    "pretrained-sac": "the shipped SAC follower (agents/pretrained/sac: the median training seed of its "
                      "recipe)",
    "pretrained-td3": "the shipped TD3 follower (agents/pretrained/td3: the median training seed of its "
                      "recipe)",
    "pretrained-ppo_lstm": "the shipped RecurrentPPO follower (agents/pretrained/ppo_lstm: the median "
                           "training seed of its recipe)",
    "pretrained-formation": "the shipped PPO follower trained in chains of 3 (vfl train --env formation; "
                            "agents/pretrained/formation: the median training seed of its recipe), for "
                            "chains",
}

_BUILDERS: dict[str, Callable[[Any], Any]] = {
    "random": lambda env: RandomPolicy(),
    "fl-full": lambda env: FeedbackLinearizationPolicy.from_env(env, feedforward="full"),
    "fl-speed": lambda env: FeedbackLinearizationPolicy.from_env(env, feedforward="speed"),
    "fl-none": lambda env: FeedbackLinearizationPolicy.from_env(env, feedforward="none"),
    "observer": lambda env: ObserverLinearPolicy.from_env(env),
    "observer-tuned": lambda env: ObserverLinearPolicy.from_env(env, **_tuned("observer")),
    "fl-tuned": lambda env: FeedbackLinearizationPolicy.from_env(env, **_tuned("fl")),
    "observer-comp": lambda env: ObserverLinearPolicy.from_env(env, compensate=True,
                                                               **_tuned("observer-comp")),
    "fl-comp": lambda env: FeedbackLinearizationPolicy.from_env(env, compensate=True, **_tuned("fl-comp")),
    "pretrained": lambda env: _sb3_policy(None, env),
    "pretrained-ppo": lambda env: _shipped_policy("pretrained-ppo", env),
    "pretrained-sac": lambda env: _shipped_policy("pretrained-sac", env),
    "pretrained-td3": lambda env: _shipped_policy("pretrained-td3", env),
    "pretrained-ppo_lstm": lambda env: _shipped_policy("pretrained-ppo_lstm", env),
    "pretrained-formation": lambda env: _shipped_policy("pretrained-formation", env),
}

#: specs of the form ``prefix:ARGUMENT`` -> builder ``(argument, env) -> policy``
_PREFIXES: dict[str, Callable[[str, Any], Any]] = {"sb3": lambda path, env: _sb3_policy(path, env),
                                                   "rllib": lambda path, env: _rllib_policy(path, env)}


def _tuned(policy: str) -> dict[str, Any]:
    """Constructor keywords from the shipped ``agents/pretrained/{policy}-tuned.json``."""
    from agents.policies.tuned import load_tuned

    return load_tuned(policy)


def _sb3_policy(path: str | None, env: Any) -> Any:
    """A saved SB3 follower (None: the shipped one), checked against ``env``'s observation."""
    from agents.policies.sb3 import PRETRAINED_DIR, load_policy

    if path == "":
        raise ValueError("policy spec 'sb3:PATH' needs a PATH (a vfl train run directory or a model .zip)")
    return load_policy(PRETRAINED_DIR if path is None else path, env)


def _shipped_policy(spec: str, env: Any) -> Any:
    """A shipped per-algorithm follower (``pretrained-ppo``, ...); ``ValueError`` if not shipped."""
    return _sb3_policy(str(_shipped_folder(spec)), env)


def _shipped_folder(spec: str):
    """The folder of a shipped follower's spec; ``ValueError`` if this install has none."""
    from agents.policies.shipped import shipped_dir

    folder = shipped_dir(spec)
    if folder is None or not (folder / "model.zip").is_file():
        raise ValueError(f"policy {spec!r} is not shipped with this install (no {folder}/model.zip)")
    return folder


def _rllib_policy(path: str, env: Any) -> Any:
    """An RLlib checkpoint of ``vfl train --backend rllib`` (needs the ``rllib`` extra)."""
    try:
        import ray.rllib  # noqa: F401
    except ImportError as exc:
        raise ValueError(f"policy spec 'rllib:{path}' needs Ray RLlib, which is not installed ({exc}); "
                         "install the 'rllib' extra in a venv of its own (ray[rllib] pins "
                         "gymnasium==1.2.2): make test-rllib builds one in .venv-rllib") from exc
    from agents.policies.rllib import load_policy

    return load_policy(path, env)


#: env keywords each spec needs (a harness may pass them when it builds the env for that spec)
ENV_REQUIREMENTS: dict[str, dict[str, str]] = {
    "fl-full": {"sensing": "pose", "leader_velocity": "known"},
    "fl-speed": {"sensing": "pose"},
    "fl-none": {"sensing": "pose"},
    "fl-tuned": {"sensing": "pose"},
    "observer-tuned": {"sensing": "pose"},
    "observer-comp": {"sensing": "pose"},
    "fl-comp": {"sensing": "pose"},
}


#: the env keywords a policy may ask for (what it observes); everything else is the scenario's
OBSERVATION_KEYWORDS = ("sensing", "leader_velocity")


def factory_env_keywords(factory: Any, name: str) -> dict[str, Any]:
    """The env keywords a policy factory declares in its ``env_keywords`` attribute (``{}`` if none),
    e.g. ``make.env_keywords = {"sensing": "pose"}``; a harness builds that policy's env with them."""
    keywords = getattr(factory, "env_keywords", None)
    if keywords is None:
        return {}
    if not isinstance(keywords, dict) or not all(isinstance(k, str) for k in keywords):
        raise ValueError(f"policy {name!r}: env_keywords must be a dict of env keyword -> value, "
                         f"got {keywords!r}")
    other = sorted(set(keywords) - set(OBSERVATION_KEYWORDS))
    if other:  # the leader, slot, dt and noise stay common to every policy of a benchmark
        raise ValueError(f"policy {name!r}: env_keywords may set only the observation keywords "
                         f"{list(OBSERVATION_KEYWORDS)}, got {other} (the leader, slot, dt and noise are "
                         "the benchmark's, the same for every policy)")
    return dict(keywords)


def policy_env_keywords(spec: str) -> dict[str, Any]:
    """The env keywords policy ``spec`` needs (its observation settings): :data:`ENV_REQUIREMENTS`
    for the built-ins, the saved metadata of ``pretrained``/``sb3:PATH``, a factory's ``env_keywords``."""
    name, spec = parse_spec(spec)
    if spec in ENV_REQUIREMENTS:
        return dict(ENV_REQUIREMENTS[spec])
    from agents.policies.shipped import shipped_dir

    if shipped_dir(spec) is not None or spec.startswith("sb3:"):
        from agents.policies.sb3 import read_meta

        meta = read_meta(_shipped_folder(spec) if shipped_dir(spec) is not None else spec[4:])
        return {k: meta[k] for k in ("sensing", "leader_velocity") if k in meta}
    if spec not in _BUILDERS and is_user_spec(spec):
        return factory_env_keywords(load_attribute(spec), name)
    return {}


def build_from_factory(factory: Any, env: Any, name: str, spec: str | None = None) -> CheckedPolicy:
    """``factory(env)`` behind the protocol check; its errors are prefixed with ``spec`` (or ``name``)."""
    label = f"policy spec {spec!r}" if spec else f"policy {name!r}"
    if not callable(factory):
        raise ValueError(f"{label}: {type(factory).__name__} {factory!r} is not a factory "
                         "(a callable env -> policy)")
    try:
        policy = factory(env)
    except Exception as exc:
        raise ValueError(f"{label}: {getattr(factory, '__name__', 'the factory')}(env) raised "
                         f"{type(exc).__name__}: {exc}") from exc
    return checked_policy(policy, name)


def make_policy(spec: str, env: Any, name: str | None = None) -> CheckedPolicy:
    """Build the policy named by ``spec`` for ``env`` (see :data:`POLICY_SPECS` and
    :mod:`agents.policies.specs`), behind the protocol check
    :class:`agents.policies.specs.CheckedPolicy` (labelled ``name``, default the spec's alias or the spec).

    Raises ``ValueError`` for an unknown spec, a user factory that cannot be found or raises, or
    (from the baseline) when ``env`` cannot run it, e.g. ``fl-full`` on an env without
    ``leader_velocity="known"``.
    """
    alias, spec = parse_spec(spec)
    name = alias if name is None else name
    builder = _BUILDERS.get(spec)
    if builder is not None:
        return CheckedPolicy(builder(env), name)
    prefix, sep, argument = spec.partition(":")
    if sep and prefix in _PREFIXES:
        return CheckedPolicy(_PREFIXES[prefix](argument, env), name)
    if is_user_spec(spec):
        return build_from_factory(load_attribute(spec), env, name, spec)
    known = sorted(POLICY_SPECS) + [f"{p}:PATH" for p in sorted(_PREFIXES)]
    raise ValueError(f"policy must be one of {known}, module:factory or path/to/file.py:factory "
                     f"(each optionally NAME=SPEC), got {spec!r}")
