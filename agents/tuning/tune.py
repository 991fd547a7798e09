"""``vfl tune``: the tuned baselines' settings, chosen by a reproducible search on the training distribution.

The search is the cross-entropy method (a diagonal-Gaussian evolution strategy) over a controller's
design parameters in log space (:data:`SEARCH_SPACES`), with categorical choices (the observer's leader
model, the use of ``phi``, controller 1's feed-forward) sampled from probabilities that follow the elite.
Every generation draws fresh scenarios from :func:`agents.benchmark.distribution.sample_scenarios` (random
leaders, slots over the training annulus, ``dt``, noise, dropout; never a held-out maneuver or slot:
:func:`agents.benchmark.distribution.check_training` guards every env built here) and scores every
candidate on the same scenarios and seeds (common random numbers).

**Score** of one episode (lower is better): the RMS image-plane error ``|p - p*|`` over the episode
plus :data:`ACTION_RATE_WEIGHT` times the action rate (RMS of ``|a_k - a_{k-1}| / dt``, 1/s, on the
normalised action), plus :data:`FAILURE_PENALTY` if the episode ends early (collision or loss of
sight).  A candidate's score is the mean over its episodes.

**Budget** counts env steps (one follower, one control period) over all candidates, including the
final validation: every generation scores ``population`` candidates (the current mean among them) on
``scenarios`` fresh scenarios; when the budget is spent, the final mean and the default design are
scored on ``validation`` further scenarios, and the JSON keeps both scores.

Rollouts are batched: a generation's scenarios run as one :func:`agents.common.rollout.rollout`, one
vector env per scenario holding every candidate x seed as a row (same config, same seeds per
candidate), and each candidate's policy serves its rows of every scenario in one ``predict`` per step.

>>> args = TuneArgs(policy="fl", budget=400, population=2, elite=1, scenarios=1, validation=1, max_steps=50,
...                 out=None, progress=False)
>>> result = main(args)
>>> sorted(result["settings"]) == sorted(SEARCH_SPACES["fl"].names + SEARCH_SPACES["fl"].choice_names)
True
"""

from __future__ import annotations

import math
import shlex
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark import distribution
from agents.common.jsonable import jsonable
from agents.common.paths import write_json
from agents.policies.tuned import PRETRAINED_DIR, SEARCH_SPACES, SearchSpace, load_tuned, policy_options

__all__ = ["TuneArgs", "SearchSpace", "SEARCH_SPACES", "main", "score_settings", "policy_options",
           "ACTION_RATE_WEIGHT", "FAILURE_PENALTY", "PRETRAINED_DIR", "load_tuned"]

#: weight of the action rate (1/s) in the score, against the RMS error in image-plane units
ACTION_RATE_WEIGHT = 0.003
#: added to an episode that ends in a collision or a loss of sight
FAILURE_PENALTY = 1.0


#: env observation keywords per tuned controller (the observer uses phi when the choice says so)
_ENV_KEYWORDS = {"observer": {"sensing": "pose", "leader_velocity": "hidden"},
                 "fl": {"sensing": "pose", "leader_velocity": "hidden"}}


@dataclass
class TuneArgs:
    """Arguments of ``vfl tune`` (one field per option)."""

    policy: str = "observer"
    """which baseline to tune: ``observer`` (controller 2) or ``fl`` (controller 1)"""
    seed: int = 0
    """seed of the search (candidates and scenarios are a pure function of it)"""
    budget: int = 1_000_000
    """env steps (one follower, one control period) over all candidates and the validation"""
    out: str | None = ""
    """JSON path; "" for ``agents/pretrained/{policy}-tuned.json``, None to write nothing"""
    population: int = 8
    """candidates per generation (the current mean is one of them)"""
    elite: int = 3
    """candidates kept per generation to update the search distribution"""
    scenarios: int = 12
    """fresh training scenarios per generation (one episode of each per candidate)"""
    validation: int = 24
    """training scenarios for the final score of the result and of the default design"""
    max_steps: int | None = None
    """episode length override (None: the env's 30 s); tiny values are for tests"""
    compensate: bool = False
    """tune the baseline told the env's nominal latency and actuator lag (``compensate=True``, the
    ``observer-comp`` / ``fl-comp`` specs); the default out is then ``{policy}-comp-tuned.json``"""
    gap: dict[str, tuple[float, float]] = field(default_factory=dict)
    """reality-gap keywords drawn per scenario (``vfl train --gap``'s ranges; {}: the nominal model)"""
    progress: bool = True
    """show a progress bar"""

    def validate(self) -> None:
        if self.policy not in SEARCH_SPACES:
            raise ValueError(f"policy must be one of {sorted(SEARCH_SPACES)}, got {self.policy!r}")
        for name in ("budget", "population", "elite", "scenarios", "validation"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.elite > self.population:
            raise ValueError(f"elite = {self.elite} must be <= population = {self.population}")
        if self.max_steps is not None and (not isinstance(self.max_steps, int) or self.max_steps < 2):
            raise ValueError(f"max_steps must be None or an integer >= 2, got {self.max_steps!r}")
        if not isinstance(self.compensate, (bool, np.bool_)):
            raise ValueError(f"compensate must be True or False, got {self.compensate!r}")
        self.gap = distribution.check_gap(self.gap)

    @property
    def name(self) -> str:
        """The tuned settings' name: ``observer``, ``fl``, or with ``compensate`` ``observer-comp``, ..."""
        return f"{self.policy}-comp" if self.compensate else self.policy


# ----------------------------------------------------------------------------- settings -> policy
def _builder(policy: str, settings: dict[str, Any] | None, compensate: bool = False):
    from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy

    cls = ObserverLinearPolicy if policy == "observer" else FeedbackLinearizationPolicy
    options = {} if settings is None else policy_options(policy, settings)
    return lambda env: cls.from_env(env, compensate=compensate, **options)


# ----------------------------------------------------------------------------- rollouts
class _Clipped:
    """A candidate's factory: its policy's actions as float32 clipped to [-1, 1] (what the env gets)."""

    def __init__(self, build):
        self.build = build

    def __call__(self, env):
        return _ClippedPolicy(self.build(env))


class _ClippedPolicy:
    def __init__(self, policy):
        self.policy = policy

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        action, state = self.policy.predict(obs, state, episode_start=episode_start)
        return np.clip(np.asarray(action, dtype=np.float32).reshape(len(obs), 2), -1.0, 1.0), state


def _scenario_config(scenario: distribution.Scenario, policy: str, max_steps: int | None) -> dict[str, Any]:
    """The env config of one scenario, checked by :func:`agents.benchmark.distribution.check_training`
    (every env this module builds is): never a held-out maneuver or slot."""
    config = {**scenario.config(), **_ENV_KEYWORDS[policy]}
    if max_steps is not None:
        config["max_steps"] = max_steps
    distribution.check_training(config)
    return config


def _episode_scores(ep) -> np.ndarray:
    """Each row's score (see the module docstring) from its recorded error and actions."""
    from agents.benchmark.metrics import rms

    err, action, steps = ep["formation_error"][:, :, 0], ep["action"][:, :, 0], ep.steps[:, 0]
    failed = (ep.end_reason[:, 0] > 0) & (ep.end_reason[:, 0] < 4)  # ended by a collision or lost sight
    rate = np.sum(((action[:, 1:] - action[:, :-1]) / ep.dt) ** 2, axis=-1)
    rate_sq = np.cumsum(np.nan_to_num(rate, nan=0.0), axis=1)[:, -1] if rate.shape[1] else np.zeros(len(err))
    n_rate = np.maximum(steps - 1, 0)
    t = ep.t
    scores = np.empty(len(err))
    for i in range(len(err)):
        ok = np.isfinite(err[i])
        action_rate = math.sqrt(rate_sq[i] / n_rate[i]) if n_rate[i] else 0.0
        scores[i] = rms(t[ok], err[i, ok]) + ACTION_RATE_WEIGHT * action_rate + FAILURE_PENALTY * failed[i]
    return scores


def score_settings(policy: str, candidates: list[dict[str, Any] | None], scenarios: list,
                   seeds: list[int], max_steps: int | None = None,
                   compensate: bool = False) -> tuple[np.ndarray, int]:
    """Mean score of each candidate (None: the default design) over ``scenarios`` x ``seeds``, and
    the env steps used.  Scenarios must come from :func:`agents.benchmark.distribution.sample_scenarios`.

    One batched rollout (:func:`agents.common.rollout.rollout`) for all of them: a group per scenario
    whose rows are every candidate x seed, each candidate's policy predicting once per step for its
    rows of every scenario (built once per scenario design: :func:`agents.common.rollout.policy_key`).
    """
    from agents.common.rollout import Group, rollout

    factories = [_Clipped(_builder(policy, c, compensate)) for c in candidates]
    n_c, n_s = len(candidates), len(seeds)
    groups = [Group(_scenario_config(sc, policy, max_steps), [int(s) for _ in range(n_c) for s in seeds],
                    policy=[f for f in factories for _ in range(n_s)]) for sc in scenarios]
    total, steps = np.zeros(n_c), 0
    for ep in rollout(None, groups, record=("formation_error", "action")):
        total += _episode_scores(ep).reshape(n_c, n_s).mean(axis=1)
        steps += int(ep.steps.sum())
    return total / len(scenarios), steps


# ----------------------------------------------------------------------------- search
def _sample(space: SearchSpace, mean, sigma, probs, rng, n: int) -> list[dict[str, Any]]:
    out = []
    for i in range(n):
        x = mean if i == 0 else np.clip(mean + sigma * rng.standard_normal(mean.size), space.low, space.high)
        cand = {name: round(float(v), 6) for name, v in zip(space.names, x, strict=True)}
        for name, options, p in zip(space.choice_names, space.choices, probs, strict=True):
            cand[name] = options[int(np.argmax(p))] if i == 0 else options[int(rng.choice(len(options), p=p))]
        out.append(cand)
    return out


def main(args: TuneArgs) -> dict[str, Any]:
    """Run the search; returns (and unless ``args.out`` is None, writes) the result dict."""
    from tqdm.auto import tqdm

    args.validate()
    space = SEARCH_SPACES[args.policy]
    rng = np.random.default_rng([int(args.seed), 0x7E5E])
    mean = np.array(space.start, dtype=float)
    sigma = 0.25 * (np.array(space.high) - np.array(space.low))
    probs = [np.full(len(c), 1.0 / len(c)) for c in space.choices]
    seeds = [0]
    used, generation, history = 0, 0, []
    started = time.time()
    bar = tqdm(total=args.budget, desc=f"tune {args.policy}", unit="step", disable=not args.progress)
    # the validation cost is reserved up front (two candidates on `validation` scenarios)
    horizon_guess = args.max_steps or round(30.0 / min(distribution.TRAIN_DTS))
    reserve = 2 * args.validation * horizon_guess
    while generation == 0 or used + args.population * args.scenarios * horizon_guess + reserve <= args.budget:
        cands = _sample(space, mean, sigma, probs, rng, args.population)
        scen = distribution.sample_scenarios(args.scenarios, seed=int(args.seed) * 100_003 + generation + 1,
                                             gap=args.gap)
        scores, n = score_settings(args.policy, cands, scen, seeds, args.max_steps, args.compensate)
        used += n
        bar.update(n)
        order = np.argsort(scores, kind="stable")[: args.elite]
        elite = np.array([[cands[i][k] for k in space.names] for i in order])
        mean = elite.mean(axis=0)
        sigma = np.maximum(0.7 * sigma + 0.3 * elite.std(axis=0), 0.02)
        for j, (name, options) in enumerate(zip(space.choice_names, space.choices, strict=True)):
            counts = np.array([sum(cands[i][name] == o for i in order) for o in options], dtype=float)
            probs[j] = 0.6 * probs[j] + 0.4 * counts / counts.sum()
            probs[j] = np.maximum(probs[j], 0.05)
            probs[j] /= probs[j].sum()
        history.append({"generation": generation, "env_steps": used, "best": round(float(scores.min()), 6),
                        "mean_candidate": round(float(scores[0]), 6)})
        generation += 1
    settings = _sample(space, mean, sigma, probs, rng, 1)[0]
    val = distribution.sample_scenarios(args.validation, seed=int(args.seed) * 100_003 + 99_991, gap=args.gap)
    val_scores, n = score_settings(args.policy, [settings, None], val, seeds, args.max_steps, args.compensate)
    used += n
    bar.update(n)
    bar.close()
    result = {
        "policy": args.policy, "settings": settings,
        "options": jsonable(policy_options(args.policy, settings), digits=9),
        "seed": int(args.seed), "budget": int(args.budget), "env_steps": int(used), "generations": generation,
        "score": round(float(val_scores[0]), 6), "default_score": round(float(val_scores[1]), 6),
        "score_definition": (f"mean over {args.validation} validation training scenarios of RMS |p - p*| + "
                             f"{ACTION_RATE_WEIGHT} x action rate (1/s) + {FAILURE_PENALTY} if the episode "
                             "ends early"),
        "compensate": bool(args.compensate),
        "args": {k: v for k, v in asdict(args).items() if k not in ("out", "progress")},
        "command": _command(args), "history": history,
        "timing": {"seconds": round(time.time() - started, 1)},
    }
    if args.out is not None:
        write_json(Path(args.out) if args.out else PRETRAINED_DIR / f"{args.name}-tuned.json", result,
                   sort_keys=True)
    return result


def _command(args: TuneArgs) -> str:
    parts = ["vfl", "tune", "--policy", args.policy, "--seed", str(args.seed), "--budget", str(args.budget)]
    defaults = TuneArgs()
    for name in ("population", "elite", "scenarios", "validation", "max_steps"):
        if getattr(args, name) != getattr(defaults, name):
            parts += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    if args.compensate:
        parts.append("--compensate")
    if args.gap:
        parts += ["--gap"] + [f"{k}={lo!r}:{hi!r}" for k, (lo, hi) in args.gap.items()]  # exact
    return shlex.join(parts)
