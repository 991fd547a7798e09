"""RL Zoo's hyperparameter-file conventions, read by ``vfl train`` too: one file for both.

``python -m rl_zoo3.train --algo ppo --env vfl_env/FollowTheLeader-v1 --gym-packages vfl_env
--conf-file agents/hyperparams/ppo.yml`` loads the project's files as they are, and
:func:`read_entry` turns the same entry into the flat keys :mod:`agents.training.build` builds its envs from
(:func:`load_hyperparams` reads a file's entry for an algorithm and env kind).
An entry (one per env id) holds the algorithm's keyword arguments and the zoo's own keys:

- ``n_timesteps``, ``policy``, ``n_envs``;
- ``normalize``: ``true`` / ``false``, or VecNormalize keywords as a string,
  ``"dict(norm_obs=True, norm_reward=True)"``;
- ``policy_kwargs``: a string, ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``;
- ``env_wrapper``: the policy input, built inside each env -- a list of
  ``{agents.policies.wrappers.HistoryObservation: {length: 4}}`` (-> ``history``) and
  ``{agents.policies.wrappers.FeatureObservation: {features: slot_error}}`` (-> ``features``);
- ``vec_env_wrapper``: ``{agents.training.shaping.VecRewardShaping: {action_rate_weight: ..,
  failure_penalty: ..}}`` (-> those two keys);
- ``noise_type: normal`` with ``noise_std`` (TD3's exploration noise, -> ``action_noise_std``).

The zoo reads only the env-id entries (and ``default``): a top-level ``vfl_train`` block, keyed by
env id, holds what only ``vfl train`` builds (``scenarios``: the training distribution's groups).

>>> hp = read_entry({"policy": "MlpPolicy", "normalize": "dict(norm_obs=True, norm_reward=False)",
...                  "env_wrapper": [{"agents.policies.wrappers.HistoryObservation": {"length": 4}}]})
>>> hp["history"], hp["normalize"]
(4, {'norm_obs': True, 'norm_reward': False})
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agents.training.args import ENV_IDS

__all__ = ["read_entry", "load_hyperparams", "default_hyperparams_path", "ENV_WRAPPERS", "VEC_ENV_WRAPPERS"]

#: env_wrapper class -> {its keyword: the trainer's key}
ENV_WRAPPERS = {
    "agents.policies.wrappers.HistoryObservation": {"length": "history"},
    "agents.policies.wrappers.FeatureObservation": {"features": "features"},
}
#: vec_env_wrapper class -> {its keyword: the trainer's key}
VEC_ENV_WRAPPERS = {
    "agents.training.shaping.VecRewardShaping": {"action_rate_weight": "action_rate_weight",
                                                 "failure_penalty": "failure_penalty"},
}
# the classes' names before agents was regrouped (files written then; agents.wrappers and
# agents.shaping still re-export them)
ENV_WRAPPERS |= {k.replace("agents.policies.wrappers.", "agents.wrappers."): v
                 for k, v in ENV_WRAPPERS.items()}
VEC_ENV_WRAPPERS |= {k.replace("agents.training.shaping.", "agents.shaping."): v
                     for k, v in VEC_ENV_WRAPPERS.items()}
_ZOO_ONLY = ("env_wrapper", "vec_env_wrapper", "policy_kwargs", "normalize", "noise_type", "noise_std")


def _evaluate(key: str, text: str) -> Any:
    """A zoo string such as ``"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"``: only ``dict`` and
    ``nn`` (``torch.nn``) are names in it."""
    import torch.nn as nn

    try:
        return eval(text, {"__builtins__": {}}, {"dict": dict, "nn": nn, "True": True, "False": False})
    except Exception as exc:
        raise ValueError(f"hyperparameter {key} = {text!r} is not a dict(...) expression of numbers, "
                         f"lists and nn.<Activation>: {exc}") from exc


def _wrappers(key: str, value: Any, known: dict[str, dict[str, str]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in value if isinstance(value, list) else [value]:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) else (item, {})
        if isinstance(item, dict) and len(item) != 1:
            raise ValueError(f"hyperparameter {key}: each entry is one {{class: keywords}}, got {item!r}")
        if name not in known:
            raise ValueError(f"hyperparameter {key}: vfl train knows {sorted(known)}, got {name!r}")
        for arg, value_ in (kwargs or {}).items():
            if arg not in known[name]:
                raise ValueError(f"hyperparameter {key}: {name} takes {sorted(known[name])}, got {arg!r}")
            out[known[name][arg]] = value_
    return out


def read_entry(entry: dict[str, Any], extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The flat keys of :mod:`agents.training.build` from one zoo entry (and its ``vfl_train`` block)."""
    hp = {k: v for k, v in entry.items() if k not in _ZOO_ONLY}
    if isinstance(entry.get("policy_kwargs"), str):
        hp["policy_kwargs"] = _evaluate("policy_kwargs", entry["policy_kwargs"])
    elif entry.get("policy_kwargs") is not None:
        hp["policy_kwargs"] = dict(entry["policy_kwargs"])
    norm = entry.get("normalize", True)
    hp["normalize"] = _evaluate("normalize", norm) if isinstance(norm, str) else norm
    if "env_wrapper" in entry:
        hp.update(_wrappers("env_wrapper", entry["env_wrapper"], ENV_WRAPPERS))
    if "vec_env_wrapper" in entry:
        hp.update(_wrappers("vec_env_wrapper", entry["vec_env_wrapper"], VEC_ENV_WRAPPERS))
    if "noise_type" in entry or "noise_std" in entry:
        if "action_noise_std" in entry:  # two values of one setting: which one trains is not for us to guess
            raise ValueError(f"hyperparameters noise_std ({entry.get('noise_std')!r}) and action_noise_std "
                             f"({entry['action_noise_std']!r}) are one setting, TD3's exploration noise: "
                             "give one of them (the zoo's form: noise_type: normal, noise_std: VALUE)")
        if entry.get("noise_type") != "normal":
            raise ValueError(f"hyperparameter noise_type: vfl train knows 'normal' (with noise_std), "
                             f"got {entry.get('noise_type')!r}")
        if "noise_std" not in entry:
            raise ValueError("hyperparameter noise_type: normal needs noise_std (the Gaussian's std on the "
                             "normalised action), which the entry does not give")
        hp["action_noise_std"] = float(entry["noise_std"])
    both = sorted(set(hp) & set(extra or {}))
    if both:  # two values of one setting, as above
        raise ValueError(f"hyperparameters {both} are given both in the entry and in its vfl_train block: "
                         "give each in one place (what the zoo passes to the algorithm in the entry, what "
                         "only vfl train builds in the vfl_train block)")
    hp.update(extra or {})
    return hp


def default_hyperparams_path(algo: str) -> Path:
    """The shipped file of ``algo``: ``agents/hyperparams/{algo}.yml``."""
    return Path(__file__).resolve().parents[1] / "hyperparams" / f"{algo}.yml"


def load_hyperparams(algo: str, env: str = "single", path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameters for ``algo`` on ``env`` from an RL Zoo hyperparameter file, as the flat keys
    :mod:`agents.training.build` builds from (:func:`read_entry`; the file's ``vfl_train`` block adds
    ours)."""
    import yaml

    path = Path(path) if path is not None else default_hyperparams_path(algo)
    if not path.is_file():
        raise ValueError(f"hyperparams file {str(path)!r} does not exist")
    table = yaml.safe_load(path.read_text()) or {}
    key = ENV_IDS[env]
    if key not in table:
        raise ValueError(f"hyperparams file {str(path)!r} has no entry {key!r}; it has {sorted(table)}")
    return read_entry(table[key], (table.get("vfl_train") or {}).get(key))
