"""An RLlib checkpoint of ``vfl train --backend rllib`` as a policy with SB3's ``predict``.

``RLlibPolicy.load(path)`` takes the checkpoint directory that ``Algorithm.save_to_path`` wrote (it
holds ``rllib_checkpoint.json``) or a run directory of ``vfl train --backend rllib`` (its
``checkpoint/``).  It restores only the shared RLModule (``learner_group/learner/rl_module/<id>``,
no Ray cluster, no env runners) and reads ``vfl_meta.json``, which the training code writes next to
the checkpoint: the module id, the observation entries and the settings an env must match.

``predict(obs, state=None, episode_start=None, deterministic=True)`` maps a batch ``(S, D)`` (or one
``(D,)``) of raw observations to actions ``(S, 2)`` clipped to ``[-1, 1]``: the mean of the module's
action distribution when ``deterministic``, a sample otherwise.  The module is memoryless, so
``state`` is passed through unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RLlibPolicy", "load_policy", "find_checkpoint", "read_meta", "META_FILE", "MODULE_ID"]

#: written by agents.training.rllib.train next to rllib_checkpoint.json
META_FILE = "vfl_meta.json"
#: the id of the one policy shared by every follower
MODULE_ID = "shared"


def find_checkpoint(path: str | Path) -> Path:
    """The RLlib checkpoint directory at ``path`` (itself, or a run directory's ``checkpoint/``)."""
    p = Path(path)
    if str(path) == "":
        raise ValueError("policy spec 'rllib:PATH' needs a PATH (a vfl train --backend rllib run "
                         "directory or an RLlib checkpoint directory)")
    for cand in (p, p / "checkpoint"):
        if (cand / "rllib_checkpoint.json").is_file():
            return cand
    if not p.exists():
        raise ValueError(f"no RLlib checkpoint at {str(p)!r}: the path does not exist")
    raise ValueError(f"{str(p)!r} is not an RLlib checkpoint: neither it nor {str(p / 'checkpoint')!r} "
                     "holds rllib_checkpoint.json (expected a directory written by Algorithm.save_to_path "
                     "or a vfl train --backend rllib run directory)")


def read_meta(path: str | Path) -> dict[str, Any]:
    """The ``vfl_meta.json`` of a checkpoint (``{}`` for one not written by ``vfl train``)."""
    meta = find_checkpoint(path) / META_FILE
    return json.loads(meta.read_text()) if meta.is_file() else {}


class RLlibPolicy:
    """A restored RLlib RLModule (a Gaussian policy over Box actions) with SB3's ``predict``."""

    def __init__(self, module: Any, meta: dict[str, Any] | None = None, path: str = "<module>",
                 seed: int | None = 0):
        self.module = module
        self.meta = dict(meta or {})
        self.path = path
        self.observation_names = tuple(self.meta["observation_names"]) \
            if "observation_names" in self.meta else None
        space = module.observation_space
        self.obs_dim = int(np.prod(space.shape))
        self.act_dim = int(np.prod(module.action_space.shape))
        self._dist_cls = module.get_inference_action_dist_cls()
        self._rng = np.random.default_rng(seed)

    @classmethod
    def load(cls, path: str | Path, env: Any | None = None) -> RLlibPolicy:
        """Restore the shared module of the checkpoint at ``path``; with ``env``, check it fits."""
        from ray.rllib.core.rl_module.rl_module import RLModule

        ckpt = find_checkpoint(path)
        meta = read_meta(ckpt)
        module_id = meta.get("module_id", MODULE_ID)
        module_dir = ckpt / "learner_group" / "learner" / "rl_module" / module_id
        if not module_dir.is_dir():
            found = sorted(q.name for q in module_dir.parent.iterdir() if q.is_dir()) \
                if module_dir.parent.is_dir() else []
            raise ValueError(f"RLlib checkpoint {str(ckpt)!r} has no RLModule {module_id!r} "
                             f"(modules found: {found})")
        module = RLModule.from_checkpoint(str(module_dir))
        module.eval()
        policy = cls(module, meta, str(ckpt))
        if env is not None:
            policy.check_env(env)
        return policy

    @property
    def expects(self) -> str:
        names = f" with entries {self.observation_names}" if self.observation_names else ""
        return f"observations of shape ({self.obs_dim},){names}"

    def check_env(self, env: Any) -> None:
        """``ValueError`` unless one follower's observation in ``env`` is what the module was trained on."""
        from agents.policies.sb3 import check_follower_observation

        check_follower_observation(env, self, f"RLlib checkpoint {self.path!r}", noun="checkpoint")

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        import torch

        from agents.policies.sb3 import observation_batch

        batch, single = observation_batch(observation, self, f"RLlib checkpoint {self.path!r}")
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.from_numpy(batch)})
            dist = self._dist_cls.from_logits(out["action_dist_inputs"])
            if deterministic:
                action = dist.to_deterministic().sample()
            else:
                torch.manual_seed(int(self._rng.integers(2**31)))
                action = dist.sample()
        action = np.clip(action.numpy().astype(np.float32).reshape(-1, self.act_dim), -1.0, 1.0)
        return (action[0] if single else action), state


def load_policy(path: str | Path, env: Any | None = None) -> RLlibPolicy:
    """:meth:`RLlibPolicy.load`."""
    return RLlibPolicy.load(path, env)
