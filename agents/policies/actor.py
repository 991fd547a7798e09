"""The deterministic action of a saved SB3 (or sb3-contrib RecurrentPPO) actor as a numpy pass.

:class:`NumpyActor` holds the actor's steps (``linear`` / ``tanh`` / ``relu``, and a recurrent actor's
``lstm`` first) in float64 and applies them to each row on its own (``numpy.matmul`` over a stack of
``(1, D)`` rows), so a row's action does not depend on the batch it came in or on torch's threads.
:meth:`NumpyActor.of` takes the steps from a loaded model; :mod:`agents.policies.saved` reads the same
arrays from the model's files.  :class:`agents.policies.sb3.SB3Policy` uses it (see that module's
docstring for what is covered and what runs through torch instead).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NumpyActor"]


class _Unsupported(Exception):
    """An actor the numpy pass does not cover (the message says why)."""


def _layers(module: Any, what: str) -> list[tuple[str, Any]]:
    """``module`` (a Linear, an activation or a Sequential of them) as numpy steps."""
    from torch import nn

    if isinstance(module, nn.Sequential):
        return [step for i, m in enumerate(module) for step in _layers(m, f"{what}[{i}]")]
    if isinstance(module, nn.Linear):
        weight = module.weight.detach().cpu().numpy().astype(np.float64)
        bias = (module.bias.detach().cpu().numpy().astype(np.float64) if module.bias is not None
                else np.zeros(weight.shape[0]))
        return [("linear", (np.ascontiguousarray(weight.T), bias))]
    if isinstance(module, nn.Tanh):
        return [("tanh", None)]
    if isinstance(module, nn.ReLU):
        return [("relu", None)]
    if isinstance(module, (nn.Identity, nn.Flatten)):
        return []
    raise _Unsupported(f"{what} is a {type(module).__name__} (the numpy pass knows Linear, Tanh, ReLU, "
                       "Identity)")


def _lstm_step(lstm: Any) -> tuple[str, Any]:
    """A one-layer torch LSTM (with biases, unidirectional, no projection) as the numpy step
    ``("lstm", (w_ih.T, w_hh.T, b_ih + b_hh))``."""
    if (lstm.num_layers != 1 or not lstm.bias or lstm.bidirectional or getattr(lstm, "proj_size", 0)
            or lstm.batch_first):
        raise _Unsupported(f"the actor's LSTM has {lstm.num_layers} layers, bias={lstm.bias}, "
                           f"bidirectional={lstm.bidirectional} (the numpy pass knows one layer with biases)")

    def array(name: str) -> np.ndarray:
        return getattr(lstm, name).detach().cpu().numpy().astype(np.float64)

    w_ih, w_hh = (np.ascontiguousarray(array(f"weight_{g}_l0").T) for g in ("ih", "hh"))
    return ("lstm", (w_ih, w_hh, array("bias_ih_l0") + array("bias_hh_l0")))


def _flat_extractor(extractor: Any, what: str) -> None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(extractor, FlattenExtractor):
        raise _Unsupported(f"{what} is a {type(extractor).__name__}, not a FlattenExtractor")


class NumpyActor:
    """The deterministic action of an SB3 model's actor as a numpy pass (see the module docstring):
    ``actor(obs)`` with ``obs (B, D)`` float32 (normalised, as the model sees it) gives SB3's
    ``model.predict(obs, deterministic=True)[0]``, ``(B, A)`` float32, each row on its own.
    :meth:`of` builds it, or raises ``ValueError`` saying why the model is not covered."""

    def __init__(self, steps: list[tuple[str, Any]], squash: bool, action_space: Any):
        #: a recurrent actor's LSTM (sb3-contrib's RecurrentPPO): the first step ``("lstm", (w_ih.T,
        #: w_hh.T, b_ih + b_hh))``, float64, gates in torch's order i, f, g, o; None for an MLP
        self.lstm = steps[0][1] if steps and steps[0][0] == "lstm" else None
        #: the LSTM's hidden size (0: no LSTM); its state per row is ``(h, c)``, ``2 * lstm_size`` numbers
        self.lstm_size = 0 if self.lstm is None else int(self.lstm[1].shape[0])
        self.steps = steps[1:] if self.lstm is not None else steps
        self.squash = squash
        self.low = np.asarray(action_space.low, dtype=np.float32)
        self.high = np.asarray(action_space.high, dtype=np.float32)
        self.shape = tuple(action_space.shape)

    @classmethod
    def of(cls, model: Any) -> NumpyActor:
        from gymnasium import spaces
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy

        policy = model.policy
        try:
            if not isinstance(policy.action_space, spaces.Box):
                raise _Unsupported(f"the action space is a {type(policy.action_space).__name__}, not a Box")
            lstm = []
            if getattr(policy, "lstm_actor", None) is not None:  # sb3-contrib's RecurrentPPO
                lstm = [_lstm_step(policy.lstm_actor)]
            if isinstance(policy, ActorCriticPolicy):  # PPO, A2C (RecurrentPPO: its LSTM first)
                if type(policy.action_dist) is not DiagGaussianDistribution:
                    raise _Unsupported(f"the action distribution is a {type(policy.action_dist).__name__} "
                                       "(gSDE or not Gaussian)")
                _flat_extractor(policy.pi_features_extractor, "the policy's features extractor")
                steps = (lstm + _layers(policy.mlp_extractor.policy_net, "mlp_extractor.policy_net")
                         + _layers(policy.action_net, "action_net"))
                if type(policy.mlp_extractor).__name__ != "MlpExtractor":
                    raise _Unsupported(f"the extractor is a {type(policy.mlp_extractor).__name__}")
                return cls(steps, bool(policy.squash_output), policy.action_space)
            actor = getattr(policy, "actor", None)
            if actor is None:
                raise _Unsupported(f"{type(policy).__name__} has neither an actor-critic MLP nor an actor")
            _flat_extractor(actor.features_extractor, "the actor's features extractor")
            if hasattr(actor, "latent_pi"):  # SAC: tanh of the squashed Gaussian's mean
                if getattr(actor, "use_sde", False):
                    raise _Unsupported("the SAC actor uses gSDE")
                steps = _layers(actor.latent_pi, "actor.latent_pi") + _layers(actor.mu, "actor.mu")
                return cls(steps + [("tanh", None)], bool(policy.squash_output), policy.action_space)
            return cls(_layers(actor.mu, "actor.mu"), bool(policy.squash_output), policy.action_space)  # TD3
        except _Unsupported as exc:
            raise ValueError(f"{type(model).__name__} with {type(policy).__name__}: {exc}") from None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.lstm is not None:
            raise ValueError("a recurrent actor needs its LSTM state: call NumpyActor.recurrent")
        return self._mlp(np.asarray(obs, dtype=np.float64).reshape(len(obs), 1, -1))

    def recurrent(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A recurrent actor's ``(actions, new state)`` for ``obs (B, D)`` and the LSTM state ``(B, 2H)``
        float64 (``h`` then ``c``; zeros at an episode's start, as RecurrentPPO resets it); each row
        on its own, as :meth:`__call__`."""
        w_ih, w_hh, bias = self.lstm
        n, size = len(obs), self.lstm_size
        h, c = state[:, :size], state[:, size:]
        x = np.asarray(obs, dtype=np.float64).reshape(n, 1, -1)
        gates = np.matmul(x, w_ih) + np.matmul(h.reshape(n, 1, size), w_hh) + bias
        gates = gates.reshape(n, 4 * size)
        sigmoid = lambda z: 0.5 * (1.0 + np.tanh(0.5 * z))  # noqa: E731 - no overflow for large |z|
        i, f = sigmoid(gates[:, :size]), sigmoid(gates[:, size:2 * size])
        g, o = np.tanh(gates[:, 2 * size:3 * size]), sigmoid(gates[:, 3 * size:])
        c = f * c + i * g
        h = o * np.tanh(c)
        return self._mlp(h.reshape(n, 1, size).copy()), np.concatenate([h, c], axis=1)

    def _mlp(self, h: np.ndarray) -> np.ndarray:
        for kind, arg in self.steps:
            if kind == "linear":
                weight, bias = arg
                h = np.matmul(h, weight)  # one (1, D) @ (D, E) product per row: no row sees another
                h += bias
            elif kind == "tanh":
                np.tanh(h, out=h)
            else:
                np.maximum(h, 0.0, out=h)
        actions = h.astype(np.float32).reshape((-1, *self.shape))
        if self.squash:  # SB3's unscale_action, in its float32
            return self.low + (0.5 * (actions + 1.0) * (self.high - self.low))
        return np.clip(actions, self.low, self.high)
