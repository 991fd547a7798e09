"""The tuned baselines ``observer-tuned`` and ``fl-tuned``: how a controller's settings are searched
and turned into its constructor keywords, and the shipped settings files.

``vfl tune`` (:mod:`agents.tuning.tune`) searches :data:`SEARCH_SPACES` and writes
``agents/pretrained/{policy}-tuned.json``; the policy specs ``observer-tuned`` and ``fl-tuned``
(:mod:`agents.policies.registry`) read it back with :func:`load_tuned`.  Both sides turn settings
into keywords with :func:`policy_options`, so the two cannot drift apart.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.shipped import PRETRAINED_DIR

__all__ = ["SearchSpace", "SEARCH_SPACES", "policy_options", "load_tuned", "PRETRAINED_DIR"]


@dataclass(frozen=True)
class SearchSpace:
    """Continuous parameters searched as ``log10`` values in ``[low, high]`` (start at ``start``),
    and categorical ones (start uniform)."""

    names: list[str]
    low: list[float]
    high: list[float]
    start: list[float]
    choice_names: list[str] = field(default_factory=list)
    choices: list[list[Any]] = field(default_factory=list)


#: observer: LQR Q diagonal (x1, x2, x3) and R_v (R_w = 1: only the ratio matters), Kalman W diagonal
#: (x1, x2, x3, v_l, w_l) and V_phi (V_p = 1e-4 fixed: only the ratio matters); fl: the navigation
#: function's k1, k2 and the diagonal gain K.  Starts are the shipped defaults.
SEARCH_SPACES: dict[str, SearchSpace] = {
    "observer": SearchSpace(
        names=["q1", "q2", "q3", "r_v", "w1", "w2", "w3", "w_v", "w_w", "v_phi"],
        low=[-1.0, -1.0, -2.0, -2.0, -6.0, -6.0, -6.0, -3.0, -3.0, -4.0],
        high=[4.0, 4.0, 3.0, 2.0, -1.0, -1.0, -1.0, 1.0, 1.0, 0.0],
        start=[2.0, 2.0, math.log10(1 / 0.09), 0.0, -3.0, -3.0, -3.0, math.log10(0.25), math.log10(0.25),
               -2.0],
        choice_names=["leader_model", "use_phi"],
        choices=[["random_walk", "decaying"], [True, False]],
    ),
    "fl": SearchSpace(
        names=["k1", "k2", "gain_r", "gain_psi"],
        low=[-1.5, -1.5, -1.0, -1.0],
        high=[1.5, 1.5, 1.5, 1.5],
        start=[math.log10(2.0), 0.0, math.log10(3.0), math.log10(3.0)],
        choice_names=["feedforward"],
        choices=[["speed", "none"]],
    ),
}

def policy_options(policy: str, settings: dict[str, Any]) -> dict[str, Any]:
    """Constructor keywords of the baseline for tuned ``settings`` (log10 values and choices)."""
    if policy == "observer":
        e = {k: 10.0 ** settings[k] for k in SEARCH_SPACES["observer"].names}
        return {"method": "lqr", "Q": (e["q1"], e["q2"], e["q3"]), "R": (e["r_v"], 1.0),
                "observer_method": "lqe", "W": (e["w1"], e["w2"], e["w3"], e["w_v"], e["w_w"]),
                "V": (1e-4, 1e-4, e["v_phi"]), "leader_model": settings["leader_model"],
                "use_phi": bool(settings["use_phi"]), "feedforward": "exact"}
    if policy == "fl":
        e = {k: 10.0 ** settings[k] for k in SEARCH_SPACES["fl"].names}
        return {"k1": e["k1"], "k2": e["k2"], "gain": np.diag([e["gain_r"], e["gain_psi"]]),
                "feedforward": settings["feedforward"]}
    raise ValueError(f"policy must be one of {sorted(SEARCH_SPACES)}, got {policy!r}")


def load_tuned(policy: str, path: str | Path | None = None) -> dict[str, Any]:
    """Constructor keywords of the shipped tuned ``policy`` from its JSON: ``observer`` or ``fl``
    (``{policy}-tuned.json``), or ``observer-comp`` / ``fl-comp``, tuned with ``compensate=True``
    (``vfl tune --compensate``, ``{policy}-comp-tuned.json``)."""
    names = ("observer", "fl", "observer-comp", "fl-comp")
    if policy not in names:
        raise ValueError(f"policy must be one of {names}, got {policy!r}")
    base, _, suffix = policy.partition("-")
    compensate = suffix == "comp"
    path = Path(path) if path is not None else PRETRAINED_DIR / f"{policy}-tuned.json"
    try:
        payload = json.loads(path.read_text())
    except FileNotFoundError as exc:
        flag = " --compensate" if compensate else ""
        raise ValueError(f"no tuned settings at {path}: run `vfl tune --policy {base}{flag}` first") from exc
    if payload.get("policy") != base or bool(payload.get("compensate", False)) != compensate:
        held = f"{payload.get('policy')}{'-comp' if payload.get('compensate') else ''}"
        raise ValueError(f"{path} holds tuned settings for {held!r}, not {policy!r}")
    return policy_options(base, payload["settings"])
