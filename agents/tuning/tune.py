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

Rollouts are batched: one :class:`vfl_env.FollowTheLeaderVectorEnv` per scenario holds every candidate
x seed as a row (same config, same seeds per candidate), and each candidate's policy serves its rows.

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
from dataclasses import asdict, dataclass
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


# ----------------------------------------------------------------------------- settings -> policy
def _builder(policy: str, settings: dict[str, Any] | None):
    from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy

    cls = ObserverLinearPolicy if policy == "observer" else FeedbackLinearizationPolicy
    options = {} if settings is None else policy_options(policy, settings)
    return lambda env: cls.from_env(env, **options)


# ----------------------------------------------------------------------------- rollouts
def _make_env(num_envs: int, config: dict[str, Any]):
    """The one place this module builds an env: after :func:`agents.benchmark.distribution.check_training`."""
    from vfl_env import FollowTheLeaderVectorEnv

    distribution.check_training(config)
    return FollowTheLeaderVectorEnv(num_envs=num_envs, **config)


def _scenario_scores(builders: list, scenario: distribution.Scenario, seeds: list[int], policy: str,
                     max_steps: int | None) -> tuple[np.ndarray, int]:
    """Per-candidate mean episode score on one scenario, and the env steps used."""
    from agents.benchmark.metrics import rms

    config = {**scenario.config(), **_ENV_KEYWORDS[policy]}
    if max_steps is not None:
        config["max_steps"] = max_steps
    n_c, n_s = len(builders), len(seeds)
    env = _make_env(n_c * n_s, config)
    policies = [b(env) for b in builders]
    obs, info = env.reset(seed=[int(s) for c in range(n_c) for s in seeds])
    horizon, dt = env.config.horizon, env.config.dt
    rows = n_c * n_s
    err = np.full((rows, horizon + 1), np.nan)
    err[:, 0] = info["formation_error"]
    rate_sq, n_rate = np.zeros(rows), np.zeros(rows)
    last = np.full((rows, 2), np.nan)
    live, failed, steps = np.ones(rows, dtype=bool), np.zeros(rows, dtype=bool), 0
    states = [None] * n_c
    for k in range(horizon):
        action = np.zeros((rows, 2), dtype=np.float32)
        for c, pol in enumerate(policies):
            sl = slice(c * n_s, (c + 1) * n_s)
            a, states[c] = pol.predict(obs[sl], states[c], episode_start=np.full(n_s, k == 0))
            action[sl] = np.clip(np.asarray(a, dtype=np.float32).reshape(n_s, 2), -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(action)
        steps += int(live.sum())
        if k > 0:
            rate_sq[live] += np.sum(((action[live] - last[live]) / dt) ** 2, axis=-1)
            n_rate[live] += 1
        last = action.astype(float)
        err[live, k + 1] = info["formation_error"][live]
        done = (terminated | truncated) & live
        failed |= done & terminated
        live &= ~done
        if not live.any():
            break
    env.close()
    t = np.arange(horizon + 1) * dt
    scores = np.empty(rows)
    for i in range(rows):
        ok = np.isfinite(err[i])
        action_rate = math.sqrt(rate_sq[i] / n_rate[i]) if n_rate[i] else 0.0
        scores[i] = rms(t[ok], err[i, ok]) + ACTION_RATE_WEIGHT * action_rate + FAILURE_PENALTY * failed[i]
    return scores.reshape(n_c, n_s).mean(axis=1), steps


def score_settings(policy: str, candidates: list[dict[str, Any] | None], scenarios: list,
                   seeds: list[int], max_steps: int | None = None) -> tuple[np.ndarray, int]:
    """Mean score of each candidate (None: the default design) over ``scenarios`` x ``seeds``, and
    the env steps used.  Scenarios must come from :func:`agents.benchmark.distribution.sample_scenarios`."""
    builders = [_builder(policy, c) for c in candidates]
    total, steps = np.zeros(len(candidates)), 0
    for sc in scenarios:
        s, n = _scenario_scores(builders, sc, seeds, policy, max_steps)
        total += s
        steps += n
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
        scen = distribution.sample_scenarios(args.scenarios, seed=int(args.seed) * 100_003 + generation + 1)
        scores, n = score_settings(args.policy, cands, scen, seeds, args.max_steps)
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
    val = distribution.sample_scenarios(args.validation, seed=int(args.seed) * 100_003 + 99_991)
    val_scores, n = score_settings(args.policy, [settings, None], val, seeds, args.max_steps)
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
        "args": {k: v for k, v in asdict(args).items() if k not in ("out", "progress")},
        "command": _command(args), "history": history,
        "timing": {"seconds": round(time.time() - started, 1)},
    }
    if args.out is not None:
        write_json(Path(args.out) if args.out else PRETRAINED_DIR / f"{args.policy}-tuned.json", result,
                   sort_keys=True)
    return result


def _command(args: TuneArgs) -> str:
    parts = ["vfl", "tune", "--policy", args.policy, "--seed", str(args.seed), "--budget", str(args.budget)]
    defaults = TuneArgs()
    for name in ("population", "elite", "scenarios", "validation", "max_steps"):
        if getattr(args, name) != getattr(defaults, name):
            parts += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    return shlex.join(parts)
