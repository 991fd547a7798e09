"""Policies by spec string: ``make_policy(spec, env)`` -> an object with SB3's ``predict``.

:mod:`.registry` maps the specs to builders (the baselines, ``pretrained``, ``sb3:PATH``,
``rllib:PATH``, ``module:factory``); :mod:`.specs` parses and checks specs; :mod:`.sb3` and
:mod:`.rllib` load saved SB3 models and RLlib checkpoints; :mod:`.features`, :mod:`.history` and
:mod:`.wrappers` build a learned follower's input (the slot-error features, the observation-and-action
history) for training and inference alike.
"""

from agents.policies.registry import (
    ENV_REQUIREMENTS,
    OBSERVATION_KEYWORDS,
    POLICY_SPECS,
    RandomPolicy,
    build_from_factory,
    factory_env_keywords,
    make_policy,
    policy_env_keywords,
)

__all__ = ["make_policy", "POLICY_SPECS", "ENV_REQUIREMENTS", "OBSERVATION_KEYWORDS", "RandomPolicy",
           "policy_env_keywords", "factory_env_keywords", "build_from_factory"]
