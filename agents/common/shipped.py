"""Where the shipped files live: the learned follower and the tuned settings (``agents/pretrained``).

A module of its own, in ``common`` so that every layer reads the one answer (the policies load from it,
:mod:`agents.common.provenance` hashes what it names), and so that reading the tuned settings
(``observer-tuned``) imports neither SB3 nor torch."""

from pathlib import Path

__all__ = ["PRETRAINED_DIR", "SHIPPED_ALGOS", "SHIPPED_RECIPES", "SHIPPED_NAMES", "shipped_dir"]

#: the shipped follower (``model.zip``, ``vecnormalize.pkl``, its model card) and the tuned settings
PRETRAINED_DIR = Path(__file__).resolve().parents[1] / "pretrained"

#: the algorithms with a shipped follower of their own: ``pretrained-ppo`` in ``agents/pretrained/ppo``, ...
#: (the median training seed of each one's recipe; ``pretrained`` is the best of them by the rule of
#: :mod:`agents.tools.ship`)
SHIPPED_ALGOS = ("ppo", "sac", "td3", "ppo_lstm")
#: shipped followers of a recipe other than an algorithm's single-follower one: name -> (algorithm, env
#: kind).  ``pretrained-formation`` (``agents/pretrained/formation``) is PPO trained with ``--env
#: formation`` (chains of 3, parameter sharing), for chains; not a candidate of ``pretrained``, whose
#: rule (fixed before any held-out evaluation) picks among the :data:`SHIPPED_ALGOS` followers
SHIPPED_RECIPES = {"formation": ("ppo", "formation")}
#: every ``pretrained-NAME``
SHIPPED_NAMES = SHIPPED_ALGOS + tuple(SHIPPED_RECIPES)


def shipped_dir(spec: str) -> Path | None:
    """The folder of a shipped learned follower's spec (``pretrained``, ``pretrained-ppo``, ...), or None."""
    if spec == "pretrained":
        return PRETRAINED_DIR
    algo = spec[len("pretrained-"):] if spec.startswith("pretrained-") else None
    return PRETRAINED_DIR / algo if algo in SHIPPED_NAMES else None
