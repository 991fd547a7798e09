"""The paper's two controllers as scripted baselines with Stable-Baselines3's ``predict``.

- :class:`FeedbackLinearizationPolicy`: controller 1 (Sec. IV-A), feedback linearisation of the
  separation and bearing with a navigation function; ``feedforward`` ``"full"``, ``"speed"`` or
  ``"none"``.
- :class:`ObserverLinearPolicy`: controller 2 (Sec. IV-B), linear state feedback on a Luenberger
  observer of the relative heading and the leader's velocities, from the image position alone.

Both are built with ``Policy.from_env(env, **options)`` (any vfl_env env kind) or from explicit
parameters, and only import :mod:`vfl_env.sim`.

>>> import gymnasium as gym, vfl_env
>>> from baselines import ObserverLinearPolicy
>>> env = gym.make("vfl_env/FollowTheLeader-v1", maneuver="straight", sensing="position")
>>> policy = ObserverLinearPolicy.from_env(env)
>>> obs, info = env.reset(seed=0)
>>> state = None
>>> for _ in range(400):
...     action, state = policy.predict(obs, state)
...     obs, reward, terminated, truncated, info = env.step(action)
>>> info["formation_error"] < 0.01
True
"""

from baselines.feedback_linearization import FEEDFORWARD_MODES, FeedbackLinearizationPolicy
from baselines.observer_linear import LinearDesign, ObserverLinearPolicy

__all__ = ["FeedbackLinearizationPolicy", "ObserverLinearPolicy", "LinearDesign", "FEEDFORWARD_MODES"]
