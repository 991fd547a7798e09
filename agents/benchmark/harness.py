"""The evaluation harness: policies x maneuvers x slots x noise levels x seeds, common random numbers.

Every policy meets the same leader trajectory, start and noise sequence: for each (maneuver, slot,
noise, seed) each policy's env is built with the same config (plus the observation keywords that
policy needs, e.g. ``leader_velocity="known"`` for ``fl-full``) and reset with the same seed.  The
sim draws the start and the noise key from that seed alone, and its noise is counter-based, so what
a policy does cannot change what the others see.  Each policy runs as ONE batched rollout
(:func:`agents.common.rollout.rollout`): a :class:`vfl_env.FollowTheLeaderVectorEnv` per scenario
(a :class:`vfl_env.FormationVectorEnv` for ``n_followers > 1``) holding its seeds as rows
(trajectory-identical to one ``gym.make`` env, or one ``formation_v1.parallel_env``, per seed), every
scenario in lockstep and one ``predict`` per step for all their rows; ``workers`` spreads the
policies over processes (:func:`agents.common.parallel.run_jobs`), with the same results.

By default the scenarios are the held-out ones of :mod:`agents.benchmark.distribution`: the maneuvers
:data:`DEFAULT_MANEUVERS` (never seen in training or tuning) at each of the slots
:data:`DEFAULT_SLOTS` (the paper's and three never trained on), each (maneuver, slot) one scenario.

This is a public API (``docs/policies.md``; ``vfl evaluate`` is a thin layer over it).
:func:`run` takes policy specs (``mine=./my_follower.py:make``, ``sb3:PATH``, ...), factories
``env -> policy`` or policy objects, each checked against the policy protocol
(:class:`agents.policies.specs.CheckedPolicy`), and returns a :class:`agents.benchmark.results.Benchmark`:
``records`` (one tidy dict per policy, maneuver, slot, noise, seed and follower), ``series`` (time
series for plots, keyed by ``(policy, maneuver, slot, noise)``), ``summary()`` (means over seeds),
``ranking()`` (mean RMS over all scenarios with 95 % t-intervals over seeds), ``table(name)`` and
``to_pandas(name)``, ``markdown()``, ``write_csv``, ``write_json``, ``plot`` (returns the PNG paths).

Metrics of one follower in one episode (:mod:`agents.benchmark.metrics`; image-plane units, radians, seconds):

==================  =============================================================================
``rms``             RMS of the image-plane error ``e = |p - p*|`` (controller 2's objective)
``rms_sep``         RMS of the separation error ``|r - r*|`` (controller 1's objective, with ...)
``rms_bearing``     RMS of the bearing error ``psi - psi*`` (rad), ``psi = atan2(x2, x1) - x3`` in
                    the leader's frame (``docs/errata.md``), from the exact relative state
``peak``            largest ``e`` over the episode (the start offset included)
``peak_late``       largest ``e`` from ``late`` (default 5 s) on: the maneuver, not the start
``final``           ``e`` at the last step
``settling_time``   last time ``e > settle_threshold`` (default 0.05); ``inf``: not settled
``effort``          mean of ``|a|^2`` over the episode (normalised action, as the reward's term)
``action_rate``     RMS of ``|a_k - a_{k-1}| / dt`` (1/s): how much the commands chatter
``collision``       the episode ended with ``|p| < r_min``
``lost_sight``      the episode ended with ``|p| > r_max``
``success``         the episode reached the time limit (no collision, no loss of sight, and for
                    a formation no lost parent)
==================  =============================================================================

For formations the summary adds per-follower late peaks ``peak_f<i>`` (``peak_late``: the response to
the maneuver, not to each follower's own random start), per link from a follower to its parent
follower the amplification ``amp_f<i>`` (``peak_f<i> / peak_f<parent>``: ``peak_f<i-1>`` in a chain;
a wedge, where every follower follows the leader, has none) and, for a chain, ``amplification`` (last
over first); a ratio is NaN where its denominator is below 1e-3 (a ratio of noise).

>>> bench = run(["fl-speed"], ["paper"], slots=[(1.5, 1.0)], seeds=[0], noise_levels=[0.0],
...             max_steps=40, progress=False)
>>> [r["policy"] for r in bench.records], bench.records[0]["steps"]
(['fl-speed'], 40)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from agents.benchmark import metrics
from agents.benchmark.distribution import HELD_OUT_MANEUVERS, HELD_OUT_SLOTS
from agents.benchmark.results import METRICS, Benchmark, jsonable, slot_label
from agents.common.end_reason import end_reason_name
from agents.common.paper import CONVERGED, SETTLE_TIME
from agents.common.rollout import Episodes, Step
from agents.policies import policy_env_keywords
from agents.policies.specs import check_names, checked_policy, is_user_spec, parse_spec, resolve_maneuver

__all__ = ["run", "Benchmark", "DEFAULT_POLICIES", "DEFAULT_MANEUVERS", "DEFAULT_SLOTS", "DEFAULT_SEEDS",
           "DEFAULT_NOISE", "METRICS", "resolve_maneuver", "policy_env_keywords", "end_reason_name",
           "scenario_slots"]

#: the shipped learned follower, the tuned baselines (``vfl tune``), and the baselines at their
#: defaults (fl-full runs with leader_velocity="known": a reference row)
DEFAULT_POLICIES = ("pretrained", "observer-tuned", "fl-tuned", "observer", "fl-full", "fl-speed", "fl-none")
#: the held-out maneuvers (never seen in training or tuning); the paper's is the first
DEFAULT_MANEUVERS = HELD_OUT_MANEUVERS
#: the held-out slots: the paper's (1.5, 1.0) and three never trained on
DEFAULT_SLOTS = HELD_OUT_SLOTS
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
#: noise-free, and 1 px of pixel noise
DEFAULT_NOISE = (0.0, 1.0)
#: the series each rollout keeps (the metrics' and the plots')
_RECORD = ("formation_error", "relative_state", "action", "leader_pose", "follower_pose")

# ----------------------------------------------------------------------------- inputs
def _resolve_slots(slots: Any) -> list[tuple[float, float]]:
    try:
        out = [(float(a), float(b)) for a, b in slots]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"slots must be a sequence of (x1*, x2*) pairs, got {slots!r}") from exc
    if not out or not all(np.isfinite(out).ravel()):
        raise ValueError(f"slots must hold at least one pair of finite numbers, got {slots!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"slots must be distinct, got {slots!r}")
    return out


#: an entry of :func:`run`'s ``policies``: a spec, a ``(name, policy)`` pair, a factory or a policy
PolicyLike = str | tuple[str, Any] | Callable[[Any], Any] | Any


Entry = tuple[str, Callable[[Any], Any], dict[str, Any], bool]


def _policy_entry(name: str | None, policy: Any) -> Entry:
    """``(label, env -> checked policy, env keywords, user code?)`` for one of :func:`run`'s ``policies``."""
    from agents.policies import build_from_factory, factory_env_keywords, make_policy

    if isinstance(policy, str):
        alias, _ = parse_spec(policy)
        label = alias if name is None else name
        return (label, (lambda env: make_policy(policy, env, name=label)), policy_env_keywords(policy),
                is_user_spec(parse_spec(policy).spec))
    if callable(getattr(policy, "predict", None)) and not isinstance(policy, type):
        label = name or type(policy).__name__
        checked = checked_policy(policy, label)
        return label, (lambda env: checked), {}, True
    if callable(policy):
        label = name or getattr(policy, "__name__", None) or type(policy).__name__
        return (label, (lambda env: build_from_factory(policy, env, label)),
                factory_env_keywords(policy, label), True)
    raise ValueError(f"policy {name or policy!r}: expected a spec string, a factory env -> policy or an "
                     f"object with predict, got {type(policy).__name__} {policy!r}")


def _policy_entries(policies: Any) -> list[Entry]:
    if isinstance(policies, str):
        raise ValueError(f"policies must be a list of specs (or a dict name -> policy), got the string "
                         f"{policies!r}; write [{policies!r}]")
    if isinstance(policies, dict):
        items = [(str(k), v) for k, v in policies.items()]
    else:
        items = [(p[0], p[1]) if isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str)
                 else (None, p) for p in policies]
    entries = [_policy_entry(n, p) for n, p in items]
    if not entries:
        raise ValueError("policies must not be empty")
    check_names([e[0] for e in entries])
    return entries


# ----------------------------------------------------------------------------- episodes
def _as_episode_dict(ep: Episodes) -> dict[str, Any]:
    """One :class:`agents.common.rollout.Episodes` in the form :func:`_episode_metrics` and the
    series read: ``error (S, T + 1, N)``, ``rel``, ``action (S, T, N, 2)``, ``leader_xy (S, T + 1, 2)``
    (the leader seen by the followers that follow it, NaN once they all ended), ``follower_xy``,
    ``steps``/``end_reason (S, N)`` (names, ``""`` for the time limit), ``dt``, ``zeta``, ``slots``."""
    roots = np.flatnonzero(ep.parents < 0)
    return {"error": ep["formation_error"], "rel": ep["relative_state"], "action": ep["action"],
            "leader_xy": np.fmax.reduce(ep["leader_pose"][:, :, roots, :2], axis=2),
            "follower_xy": ep["follower_pose"][..., :2], "steps": ep.steps,
            "end_reason": np.array([[end_reason_name(c) for c in row] for row in ep.end_reason],
                                   dtype=object),
            "dt": ep.dt, "zeta": ep.zeta, "slots": ep.slots}


def _start_options(config: dict[str, Any], start: str) -> dict[str, Any] | None:
    """The reset options of ``start``: None (the seeded start) or every follower exactly at its slot."""
    if start != "slot":
        return None
    from vfl_env.sim.config import make_config

    c = make_config(**config)
    slots = np.asarray(c.slots, dtype=float)
    if c.n_followers == 1:
        return {"relative_state": np.r_[c.zeta * slots[0], 0.0]}
    return {"relative_state": np.c_[c.zeta * slots, np.zeros(c.n_followers)]}


class _Progress:
    """The rollouts' callback: counts episodes (a seed of a scenario; a formation's followers share
    one) as their last follower ends, and shows the step."""

    def __init__(self, bar: Any, labels: list[str]):
        self.bar, self.labels = bar, labels
        self.done: dict[int, int] = {}

    def __call__(self, step: Step) -> None:
        if step.k == 0:
            return
        finished = int((~(step.live & ~step.ended)).all(axis=1).sum())
        new = finished - self.done.get(step.group, 0)
        self.done[step.group] = finished
        if step.k % 100 == 0 or new:
            self.bar.set_postfix_str(f"{self.labels[step.group]} / step {step.k}", refresh=not new)
        if new:
            self.bar.update(new)


def _episode_metrics(out: dict, j: int, i: int, *, late: float, settle_threshold: float) -> dict[str, Any]:
    """Metrics of follower ``i`` in seed ``j`` of one rollout ``out``."""
    steps = int(out["steps"][j, i])
    reason = str(out["end_reason"][j, i])
    dt, horizon = out["dt"], out["action"].shape[1]
    e = out["error"][j, : steps + 1, i]
    t = np.arange(e.size) * dt
    a = out["action"][j, :steps, i]
    sep, bearing = metrics.separation_bearing_errors(out["rel"][j, : steps + 1, i], out["slots"][i],
                                                     out["zeta"])
    ended_early = steps < horizon or reason != ""
    return {
        "rms": metrics.rms(t, e),
        "rms_sep": metrics.rms(t, sep),
        "rms_bearing": metrics.rms(t, bearing),
        "peak": metrics.peak(t, e),
        "peak_late": metrics.peak(t, e, late),
        "final": metrics.final(e),
        "settling_time": metrics.settling_time(t, e, settle_threshold) if not ended_early else float("inf"),
        "effort": metrics.effort(a),
        "action_rate": metrics.action_rate(a, dt),
        "collision": reason == "collision",
        "lost_sight": reason == "lost_sight",
        "success": not ended_early,
        "steps": steps,
        "end_reason": reason or "time_limit",
    }


# ----------------------------------------------------------------------------- the harness
def run(
    policies: Sequence[PolicyLike] | dict[str, Any] = DEFAULT_POLICIES,
    maneuvers: Sequence[Any] = DEFAULT_MANEUVERS,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    noise_levels: Sequence[float] = DEFAULT_NOISE,
    *,
    slots: Sequence[tuple[float, float]] | None = None,
    n_followers: int = 1,
    formation: str = "chain",
    start: str = "random",
    late: float = SETTLE_TIME,
    settle_threshold: float = CONVERGED,
    progress: bool = True,
    workers: int | None = 1,
    config: Mapping[str, Any] | None = None,
    **env_config: Any,
) -> Benchmark:
    """Score every policy on every (maneuver, slot, noise level, seed); see the module docstring.

    ``policies``: a list of specs of :func:`agents.policies.make_policy` (``pretrained``,
    ``sb3:PATH``, ``mine=./my_follower.py:make``, ...), of ``(name, policy)`` pairs, or a dict
    ``{name: policy}``; a policy there is a spec, a factory ``env -> policy`` (its ``env_keywords``
    attribute honoured) or an object with ``predict`` (used for every env as it is).  The names
    label the rows of every table.  A user's policy (not a built-in or saved model) runs one step
    first, so that a protocol error comes before the run.  ``maneuvers``: names, ``module:fn``,
    ``file.py:fn`` (each optionally ``NAME=...``), Maneuver objects, callables ``t -> (v, w)`` or
    ``(name, maneuver)`` pairs (:func:`agents.policies.specs.resolve_maneuver`).  ``slots``: the
    desired image-plane slots (one scenario column each; in a chain every follower keeps that slot
    behind its parent, in another formation the slot scales its default pattern,
    :func:`scenario_slots`); None: :data:`DEFAULT_SLOTS`, or ``[desired]`` when the env keyword
    ``desired`` is given (one slot; giving both is an error).  ``start``: ``"random"`` (the env's
    seeded start) or ``"slot"`` (exactly at the desired slot, heading aligned).  ``config`` (a dict)
    and the other keywords are env config applied to every scenario (``dt``, ``max_steps``,
    ``dropout``, ...; a key in both is an error).  ``progress``: a tqdm bar counting episodes (one
    per seed and scenario; a formation's followers share one).

    Each policy runs as ONE batched rollout (:func:`agents.common.rollout.rollout`): every
    scenario x seed x noise level a row of one lockstep batch, one ``predict`` per step, the policy
    built once per spec (once per :func:`agents.common.rollout.policy_key`: e.g. per ``dt``).
    ``workers``: processes for the policies (:func:`agents.common.parallel.run_jobs`, one job per
    policy; None: every core; 1, the default: this process, with per-episode progress); the
    results do not depend on it.
    """
    from agents.common.rollout import Group, rollout

    config, slots = _check_run(start, seeds, workers, config, env_config, slots)
    slot_list = _resolve_slots(DEFAULT_SLOTS if slots is None else slots)
    entries = _policy_entries(policies)
    scen = [resolve_maneuver(m) for m in maneuvers]
    if not scen:
        raise ValueError("maneuvers must not be empty")
    check_names([m[0] for m in scen], what="maneuver")
    group = {"n_followers": n_followers, "formation": formation} if n_followers > 1 else {}
    seeds = [int(s) for s in seeds]
    first = {**config, "maneuver": scen[0][1], "desired": scenario_slots({**config, **group}, slot_list[0]),
             "noise_std": float(noise_levels[0])}
    for _, build, keywords, user in entries:  # a user's policy meets the protocol check before the run
        if user:
            check = {**first, **keywords, **group, "max_steps": 1}
            rollout(build, [Group(check, seeds[:1] if group else seeds, _start_options(check, start))],
                    record=())
    cells = [(m, slot, float(noise)) for slot in slot_list for m in scen for noise in noise_levels]
    jobs, labels = _jobs(entries, cells, {**config, **group}, seeds, start)
    results = _run_jobs(jobs, labels, workers, progress, len(cells) * len(seeds))
    bench = Benchmark(n_followers=n_followers, formation=formation,
                      settings={"seeds": seeds, "noise_levels": [float(x) for x in noise_levels],
                                "slots": [list(s) for s in slot_list],
                                "start": start, "late": late, "settle_threshold": settle_threshold,
                                "config": jsonable(config)})
    _fill(bench, entries, cells, results, seeds, late=late, settle_threshold=settle_threshold)
    return bench


def _check_run(start: str, seeds: Sequence[int], workers: Any, config: Any, env_config: dict[str, Any],
               slots: Any) -> tuple[dict[str, Any], Any]:
    """:func:`run`'s checks of its plain arguments; the env config (``config`` and the keywords) and
    the slots (``desired`` becomes the one slot)."""
    if start not in ("random", "slot"):
        raise ValueError(f"start must be 'random' or 'slot', got {start!r}")
    if not seeds:
        raise ValueError("seeds must not be empty")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ValueError(f"workers must be an integer >= 1 (or None: every core), got {workers!r}")
    if config is not None and not isinstance(config, Mapping):
        raise ValueError(f"config must be a dict of env keywords, got {config!r}")
    both = sorted(set(config or {}) & set(env_config))
    if both:
        raise ValueError(f"env keywords {both} given both in config= and as keywords; give each once")
    config = {**(config or {}), **env_config}
    if "desired" in config:
        desired = config.pop("desired")
        if slots is not None:
            raise ValueError(f"give the slot either as slots={slots!r} or as desired={desired!r}, not both")
        slots = [desired]
    return config, slots


def _jobs(entries: list[Entry], cells: list, config: dict[str, Any], seeds: list[int],
          start: str) -> tuple[list, list[list[str]]]:
    """One :class:`agents.common.parallel.Job` per policy: a group per (maneuver, slot, noise) cell
    holding the seeds as rows; and each group's progress label."""
    from agents.common.parallel import Job
    from agents.common.rollout import Group

    jobs, labels = [], []
    for pname, build, keywords, _ in entries:
        groups = []
        for (_, maneuver), slot, noise in cells:
            kwargs = {**config, "maneuver": maneuver, "desired": scenario_slots(config, slot),
                      "noise_std": noise, **keywords}
            groups.append(Group(kwargs, seeds, _start_options(kwargs, start)))
        jobs.append(Job(build, groups, {"record": _RECORD}))
        labels.append([f"{pname} / {m[0]} / {slot_label(slot)} / {noise:g} px" for m, slot, noise in cells])
    return jobs, labels


def scenario_slots(config: Mapping[str, Any], slot: tuple[float, float]) -> Any:
    """The env's ``desired`` for a scenario's slot: the slot itself for one follower and for a chain
    (every link at that slot behind its parent: an echelon); for another formation the default pattern
    scaled to it (:func:`vfl_env.sim.formation.default_slots` with ``base=slot``: a V for a wedge), not
    every follower on one spot behind the leader.  The scenario keeps the slot as its label; in a V that
    had to shrink to fit ``r_max`` no follower sits exactly at it."""
    from vfl_env.sim.config import WorldConfig
    from vfl_env.sim.formation import default_slots, resolve_parents

    n = int(config.get("n_followers", 1))
    parents = resolve_parents(config.get("formation", "chain"), n)
    if parents == resolve_parents("chain", n):
        return slot
    r_min, r_max = (float(config.get(k, getattr(WorldConfig, k))) for k in ("r_min", "r_max"))
    try:
        rows = default_slots(parents, base=slot, r_min=r_min, r_max=r_max)
    except ValueError as err:  # vfl_env's advice (pass desired=[...]) is not open to a scenario: say what is
        reason = str(err).split("; pass desired")[0]
        raise ValueError(f"{reason}; a scenario spreads its slot into the default pattern of formation="
                         f"{config.get('formation', 'chain')!r}, so use fewer followers, formation 'chain' "
                         "(every link at the slot), or widen r_min..r_max") from None
    return tuple(tuple(float(v) for v in row) for row in rows)


def _run_jobs(jobs: list, labels: list[list[str]], workers: int | None, progress: bool,
              episodes: int) -> list[list[Episodes]]:
    """The jobs' rollouts over ``workers`` processes (one: here, the bar following every episode; more:
    the bar advancing a policy, ``episodes``, at a time)."""
    from tqdm.auto import tqdm

    from agents.common.parallel import default_workers, run_jobs

    bar = tqdm(total=len(jobs) * episodes, desc="evaluate", unit="episode", disable=not progress, leave=False)
    workers = min(default_workers() if workers is None else int(workers), len(jobs))
    try:
        if workers == 1 and progress:
            return [run_jobs([dataclasses.replace(job, options={**job.options,
                                                                "callback": _Progress(bar, names)})])[0]
                    for job, names in zip(jobs, labels)]
        if workers == 1:
            return run_jobs(jobs, workers=1)

        def finished(i: int, result: list[Episodes]) -> None:
            bar.set_postfix_str(labels[i][-1].split(" / ")[0])
            bar.update(episodes)

        return run_jobs(jobs, workers=workers, on_result=finished)
    finally:
        bar.close()


def _fill(bench: Benchmark, entries: list[Entry], cells: list, results: list[list[Episodes]],
          seeds: list[int], *, late: float, settle_threshold: float) -> None:
    """``bench``'s records and series from the rollouts, in the order of the tables (slot, maneuver,
    noise, policy, seed, follower)."""
    outs = [[_as_episode_dict(ep) for ep in result] for result in results]
    for c, ((mname, _), slot, noise) in enumerate(cells):
        label = slot_label(slot)
        for (pname, *_), per_policy in zip(entries, outs):
            out = per_policy[c]
            for j, seed in enumerate(seeds):
                for i in range(out["error"].shape[2]):
                    rec = {"policy": pname, "maneuver": mname, "slot": label, "noise_std": noise,
                           "seed": seed, "follower": i}
                    rec.update(_episode_metrics(out, j, i, late=late, settle_threshold=settle_threshold))
                    bench.records.append(rec)
            rel = out["rel"]
            bench.series[(pname, mname, label, noise)] = {
                "t": np.arange(out["error"].shape[1]) * out["dt"],
                "error": out["error"], "leader_xy": out["leader_xy"], "follower_xy": out["follower_xy"],
                "image_xy": rel[..., :2] / out["zeta"], "slots": out["slots"],
            }
