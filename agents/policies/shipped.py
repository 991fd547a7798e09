"""Where the shipped files live: the learned follower and the tuned settings (``agents/pretrained``).

A module of its own so that reading the tuned settings (``observer-tuned``) imports neither SB3 nor
torch (:mod:`agents.policies.sb3` imports both)."""

from pathlib import Path

__all__ = ["PRETRAINED_DIR"]

#: the shipped follower (``model.zip``, ``vecnormalize.pkl``, its model card) and the tuned settings
PRETRAINED_DIR = Path(__file__).resolve().parents[1] / "pretrained"
