"""Claim 1, string stability: does a follower's error grow from one follower to the next?

Sec. IV-A: *"consider a string of vision-based robots, each following the robot ahead of it.
Since the robots are kinematic unicycles, and each pair in the string is exponentially stable,
one can see that the interconnected system is exponentially string stable."*

Setup: the formation env (:class:`vfl_env.FormationVectorEnv`, one copy per run: trajectory-identical
to ``vfl_env.formation_v1.parallel_env``), ``formation="chain"`` of N followers, every follower at the
same slot behind its parent (an *echelon* (1.5, 1.0) or a *column* (1.5, 0.0)), all started exactly
on their slots (``reset(options={"relative_state": ...})`` with x3 = 0) so that the only excitation
is the leader's maneuver (the paper's: 1 m/s, an unannounced turn).  Every run of a study is one
batched rollout (:func:`run_chains`); one policy instance per controller predicts for all its
followers.  Per follower ``i``
(1 = the leader's follower) the image-plane error ``e_i = |p_i - p*|`` to its own parent:

- ``peak_turn``: max ``e_i`` while the leader turns;
- ``peak``: max ``e_i`` after the settling window (``t >= settle``);
- ``peak_dev``: max ``|p_i(t) - p_i(t_turn)|`` from the start of the turn on, the deviation from
  the state held just before it (for ``fl-none``, whose straight-line state is offset from the
  slot, this isolates what the maneuver adds);
- ``peak_slot``: max over ``t >= settle`` of :func:`slot_error`, the follower's distance from its
  slot in its parent's frame (what controller 1 regulates);
- the follower's smallest applied speed ``min_v``, largest ``|w|`` and the fraction of steps its turn
  rate was saturated at ``w_max`` (``w_saturated``);
- amplification ``peak_{i+1} / peak_i`` (and the same for the other two).  String stable: every
  ratio <= 1 (a ratio above ``1 + TOLERANCE`` counts as amplification).

The env's actuator limits (``v_max``, ``w_max`` = 2 m/s, 2 rad/s) cap what a follower can do, and so
what it passes down the chain.  :func:`wide_records` reruns ``wide_controllers`` with ``wide_limits``
(100 m/s, 100 rad/s: no limit is reached) and records each follower's peak turn rate and its ratio to
the follower ahead (``amp_max_abs_w``), to show whether the law itself amplifies.

(Over ~400 lines: one claim: its geometries, the rollout over them, and its table and checks.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.common.end_reason import end_reason_name
from agents.common.paper import PAPER_SLOT, SEC5_DT, SEC5_SECONDS, SETTLE_TIME
from agents.paper.claims.rollout import CONTROLLERS, env_keywords, slot_error
from vfl_env.sim.maneuvers import Paper

__all__ = ["StringSettings", "run_chain", "run_chains", "string_records", "string_summary", "wide_records",
           "TOLERANCE"]

#: a ratio above 1 + TOLERANCE counts as amplification (below it: equal within rounding)
TOLERANCE = 0.005
#: the peaks recorded per follower (see the module docstring)
PEAKS = ("peak_turn", "peak", "peak_dev", "peak_slot")


@dataclass(frozen=True)
class StringSettings:
    """Settings of the string-stability experiment (units: m, rad, s)."""

    n_followers: int = 5
    dt: float = SEC5_DT
    seconds: float = SEC5_SECONDS
    maneuver: Paper = field(default_factory=Paper)
    geometries: tuple[tuple[str, tuple[float, float]], ...] = (("echelon", PAPER_SLOT),
                                                               ("column", (1.5, 0.0)))
    settle: float = SETTLE_TIME
    controllers: tuple[str, ...] = CONTROLLERS
    #: (v_max, w_max) of the rerun without effective actuator limits, and who is rerun
    wide_limits: tuple[float, float] = (100.0, 100.0)
    wide_controllers: tuple[str, ...] = ("fl-full",)

    @classmethod
    def quick(cls) -> StringSettings:
        return cls(n_followers=3, dt=0.05, seconds=8.0, maneuver=Paper(turn_start=2.0, turn_end=4.0),
                   settle=1.0)

    @property
    def steps(self) -> int:
        return max(1, round(self.seconds / self.dt))

    @property
    def turn(self) -> tuple[float, float]:
        return (self.maneuver.turn_start, self.maneuver.turn_end)

    def describe(self) -> str:
        m = self.maneuver
        return (f"PettingZoo `formation_v1.parallel_env(n_followers={self.n_followers}, "
                f"formation=\"chain\", desired=SLOT, maneuver=Paper(speed={m.speed:g}, "
                f"turn_rate={m.turn_rate:g}, turn_start={m.turn_start:g}, turn_end={m.turn_end:g}), "
                f"dt={self.dt:g}, max_cycles={self.steps})` plus each controller's env keywords; "
                f"{self.seconds:g} s, no image noise, every follower started exactly on its slot with "
                f"x3 = 0; settling window t < {self.settle:g} s excluded from `peak`.")


def run_chains(runs: list[tuple[str, tuple[float, float]]], settings: StringSettings, progress: Any = None,
               **limits: float) -> list[dict[str, np.ndarray]]:
    """The chain runs ``(spec, slot)`` as one batched rollout (:func:`agents.common.rollout.rollout`,
    one :class:`vfl_env.FormationVectorEnv` row per run, one policy per spec); each as
    :func:`run_chain` returns it."""
    import functools

    from agents.common.rollout import Group, rollout
    from agents.policies import make_policy
    from vfl_env.sim.config import make_config

    s = settings
    factories = {spec: functools.partial(make_policy, spec) for spec, _ in runs}
    groups, w_max = [], []
    for spec, slot in runs:
        config = {"n_followers": s.n_followers, "formation": "chain", "desired": slot, "maneuver": s.maneuver,
                  "dt": s.dt, "max_steps": s.steps, "noise_std": 0.0, "dropout": 0.0, **env_keywords(spec),
                  **limits}
        c = make_config(**config)
        w_max.append(c.w_max)
        start = [(slot[0] * c.zeta, slot[1] * c.zeta, 0.0)] * s.n_followers
        groups.append(Group(config, [0], {"relative_state": start}, policy=factories[spec]))
    ticks = [0]

    def tick(step: Any) -> None:
        if progress is not None and step.k > 0:
            progress.update(1)
            ticks[0] += 1

    episodes = rollout(None, groups, record=("formation_error", "relative_state", "follower_velocity"),
                       callback=tick)
    if progress is not None and ticks[0] < s.steps * len(runs):  # a chain ended early: keep the bar honest
        progress.update(s.steps * len(runs) - ticks[0])
    out = []
    for (_, slot), ep, limit in zip(runs, episodes, w_max):
        applied = ep["follower_velocity"][0].copy()
        applied[0] = np.nan  # no step ends at t = 0
        out.append({"t": np.arange(s.steps + 1) * s.dt, "error": ep["formation_error"][0],
                    "relative_state": ep["relative_state"][0], "applied": applied,
                    "w_max": limit, "slot": np.asarray(slot, dtype=float),
                    "zeta": ep.zeta,
                    "end_reason": np.array([end_reason_name(c, lasted="truncated")
                                            for c in ep.end_reason[0]])})
    return out


def run_chain(spec: str, slot: tuple[float, float], settings: StringSettings,
              progress: Any = None, **limits: float) -> dict[str, np.ndarray]:
    """One chain run: ``t`` ``(T+1,)``, ``error`` ``(T+1, N)`` (``info["formation_error"]``),
    ``relative_state`` ``(T+1, N, 3)`` (exact x1, x2, x3 of each follower to its parent),
    ``applied`` ``(T+1, N, 2)`` (the (v, w) held over the step ending at each sample; NaN at 0 and
    after a follower ended) and ``end_reason`` ``(N,)``.  ``limits``: ``v_max``, ``w_max`` env keywords.
    The env: :class:`vfl_env.FormationVectorEnv` (one copy, seed 0; as ``formation_v1.parallel_env``)."""
    return run_chains([(spec, slot)], settings, progress, **limits)[0]


def _peak(t: np.ndarray, x: np.ndarray, start: float, end: float | None = None) -> float:
    from agents.benchmark.metrics import peak

    sel = ~np.isnan(x)
    return peak(t[sel], x[sel], start, end) if sel.any() else math.nan


def _fraction(flags: np.ndarray, valid: np.ndarray) -> float:
    return float(np.mean(flags[valid])) if valid.any() else math.nan


def chain_records(spec: str, geometry: str, slot: tuple[float, float], run: dict[str, np.ndarray],
                  settings: StringSettings) -> list[dict[str, Any]]:
    """Per-follower records of one chain run (see the module docstring)."""
    t, err, rel = run["t"], run["error"], run["relative_state"]
    pos = rel[..., :2] / run["zeta"]
    slot_err = slot_error(rel, run["slot"], run["zeta"])
    t0, t1 = settings.turn
    k0 = int(np.searchsorted(t, t0))
    out = []
    for i in range(err.shape[1]):
        dev = np.linalg.norm(pos[:, i] - pos[k0, i], axis=-1)
        rec = {
            "claim": "string_stability", "controller": spec, "geometry": geometry,
            "slot": list(slot), "follower": i + 1,
            "peak_turn": _peak(t, err[:, i], t0, t1),
            "peak": _peak(t, err[:, i], settings.settle),
            "peak_dev": _peak(t, dev, t0),
            "peak_slot": _peak(t, slot_err[:, i], settings.settle),
            "final": float(err[-1, i]),
            "min_v": float(np.nanmin(run["applied"][:, i, 0])),
            "max_abs_w": float(np.nanmax(np.abs(run["applied"][:, i, 1]))),
            "w_saturated": _fraction(np.abs(run["applied"][1:, i, 1]) >= 0.999 * run["w_max"],
                                     ~np.isnan(run["applied"][1:, i, 1])),
            "end_reason": str(run["end_reason"][i]),
        }
        for key in (*PEAKS, "max_abs_w"):
            rec[f"amp_{key}"] = rec[key] / out[-1][key] if out and out[-1][key] > 0 else math.nan
        out.append(rec)
    return out


def string_records(settings: StringSettings, progress: Any = None,
                   runs: dict | None = None) -> list[dict[str, Any]]:
    """Run every controller on every geometry; the per-follower records (``runs``, if given, is
    filled with the raw series keyed ``(controller, geometry)`` for the plots)."""
    keys = [(spec, geometry, slot) for spec in settings.controllers for geometry, slot in settings.geometries]
    chains = run_chains([(k[0], k[2]) for k in keys], settings, progress)
    records = []
    for (spec, geometry, slot), run in zip(keys, chains):
        if runs is not None:
            runs[(spec, geometry)] = run
        records += chain_records(spec, geometry, slot, run, settings)
    return records


def wide_records(settings: StringSettings, progress: Any = None) -> list[dict[str, Any]]:
    """``wide_controllers`` on every geometry with ``v_max, w_max = wide_limits``: per-follower records
    as :func:`chain_records` (``limits`` = the pair)."""
    v_max, w_max = settings.wide_limits
    keys = [(spec, geometry, slot) for spec in settings.wide_controllers
            for geometry, slot in settings.geometries]
    chains = run_chains([(k[0], k[2]) for k in keys], settings, progress, v_max=v_max, w_max=w_max)
    records = []
    for (spec, geometry, slot), run in zip(keys, chains):
        for rec in chain_records(spec, geometry, slot, run, settings):
            records.append({**rec, "limits": [v_max, w_max]})
    return records


def turn_rate_growth(records: list[dict[str, Any]], w_limit: float) -> list[tuple[float, bool]]:
    """Per link, ``max|w_f|`` of follower i+1 over follower i, and whether follower i+1 reached
    ``w_limit`` (then the ratio is a lower bound); links after the first follower at the limit are
    left out."""
    out = []
    for rec in records[1:]:
        capped = rec["max_abs_w"] >= 0.999 * w_limit
        out.append((rec["amp_max_abs_w"], capped))
        if capped:
            break
    return out


def _growth_text(growth: list[tuple[float, bool]]) -> str:
    return ", ".join(f"{'>= ' if capped else ''}x{ratio:.1f}" for ratio, capped in growth)


def string_summary(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (controller, geometry): largest amplification of each peak, and the verdict."""
    rows = []
    keys = list(dict.fromkeys((r["controller"], r["geometry"]) for r in records))
    for spec, geometry in keys:
        rs = [r for r in records if r["controller"] == spec and r["geometry"] == geometry]
        row = {"controller": spec, "geometry": geometry, "n_followers": len(rs),
               "all_survived": all(r["end_reason"] == "truncated" for r in rs)}
        for key in PEAKS:
            amps = [r[f"amp_{key}"] for r in rs[1:] if not math.isnan(r[f"amp_{key}"])]
            row[f"max_amp_{key}"] = max(amps) if amps else math.nan
            row[f"last_over_first_{key}"] = rs[-1][key] / rs[0][key] if rs[0][key] > 0 else math.nan
        row["string_stable"] = bool(row["all_survived"] and row["max_amp_peak"] <= 1 + TOLERANCE)
        row["string_stable_slot"] = bool(row["all_survived"] and row["max_amp_peak_slot"] <= 1 + TOLERANCE)
        rows.append(row)
    return rows


# ----------------------------------------------------------------------------------------- report
def feasibility(settings: StringSettings) -> list[str]:
    """Lines checking each geometry's slot against the annulus and the controllers' conditions."""
    from vfl_env.sim.config import make_config

    c = make_config()
    out = []
    for geometry, slot in settings.geometries:
        r = math.hypot(*slot)
        ok = c.r_min < r < c.r_max
        out.append(
            f"- {geometry} slot ({slot[0]:g}, {slot[1]:g}): separation r = {r:.3f} "
            f"{'inside' if ok else 'OUTSIDE'} (r_min, r_max) = ({c.r_min:g}, {c.r_max:g}); each parent's "
            f"axle is {slot[0] * c.zeta:g} m ahead and {slot[1] * c.zeta:g} m to the left of its child's "
            f"camera, which is delta = {c.delta:g} m ahead of the child's axle (axle to axle "
            f"{math.hypot(slot[0] * c.zeta + c.delta, slot[1] * c.zeta):.2f} m). Controller 1's det F = "
            f"delta / r = {c.delta / (r * c.zeta):.3f} != 0; the observer's linearisation there is "
            "checked (regulated block controllable, observable, loop modes stable) when the policy is built."
        )
    return out


def markdown(settings: StringSettings, records: list[dict], summary: list[dict],
             figures: dict[str, str], wide: list[dict] | None = None) -> str:
    """(Over ~60 lines: the claim's page, section by section, as it reads.)"""
    from agents.paper.claims.report import HEADER_NOTE, apply, fmt

    lines = [
        "# Claim 1: string stability", "", HEADER_NOTE, "",
        "> *\"consider a string of vision-based robots, each following the robot ahead of it. Since the "
        "robots are kinematic unicycles, and each pair in the string is exponentially stable, one can see "
        "that the interconnected system is exponentially string stable\"* (Sec. IV-A, controller 1)", "",
        "## Setup", "", settings.describe(), "",
        *feasibility(settings), "",
        "Per follower i (1 follows the leader; each follows the one ahead): the image error "
        "e_i = |p_i - p\\*| to its own parent (`info[\"formation_error\"]`) and the *slot error* "
        "|R(-x3) p_i - p\\*|, the follower's offset from its slot in its parent's frame (what "
        f"controller 1's separation and bearing regulate). Peaks after the settling window t >= "
        f"{settings.settle:g} s and during the turn [{settings.turn[0]:g}, {settings.turn[1]:g}) s; "
        "amplification = peak_i / peak_(i-1). String stable here: every ratio <= 1 (ratios up to "
        f"1 + {TOLERANCE:g} count as equal) and no follower lost. A ratio to a follower whose peak is "
        "almost zero (`fl-full`'s slot error of follower 1, which full feed-forward keeps at the slot) is "
        "large by construction: read it with the peaks beside it.", "",
        "## Summary", "",
    ]
    lines += apply(summary, [
        ("controller", lambda r: f"`{r['controller']}`"), ("geometry", lambda r: r["geometry"]),
        ("max ratio, image peak", lambda r: fmt(r["max_amp_peak"], 2)),
        ("last / first, image peak", lambda r: fmt(r["last_over_first_peak"], 2)),
        ("max ratio, turn peak", lambda r: fmt(r["max_amp_peak_turn"], 2)),
        ("max ratio, slot peak", lambda r: fmt(r["max_amp_peak_slot"], 2)),
        ("all followers lasted", lambda r: fmt(r["all_survived"])),
        ("string stable (image)", lambda r: "**yes**" if r["string_stable"] else "no"),
        ("string stable (slot)", lambda r: "**yes**" if r["string_stable_slot"] else "no"),
    ])
    lines += ["", "## Every follower", ""]
    lines += apply(records, [
        ("controller", lambda r: f"`{r['controller']}`"), ("geometry", lambda r: r["geometry"]),
        ("i", lambda r: str(r["follower"])),
        ("peak e, turn (m)", lambda r: fmt(r["peak_turn"])), ("ratio", lambda r: fmt(r["amp_peak_turn"], 2)),
        (f"peak e, t >= {settings.settle:g} s (m)", lambda r: fmt(r["peak"])),
        ("ratio", lambda r: fmt(r["amp_peak"], 2)),
        ("peak slot error (m)", lambda r: fmt(r["peak_slot"])),
        ("ratio", lambda r: fmt(r["amp_peak_slot"], 2)),
        ("final e (m)", lambda r: fmt(r["final"], 4)),
        ("min v_f (m/s)", lambda r: fmt(r["min_v"], 2)),
        ("max abs w_f (rad/s)", lambda r: fmt(r["max_abs_w"], 2)),
        ("w saturated", lambda r: f"{100 * r['w_saturated']:.1f}%"), ("end", lambda r: r["end_reason"]),
    ])
    if wide:
        v_max, w_max = settings.wide_limits
        title = f"## Without effective actuator limits (v_max = {v_max:g} m/s, w_max = {w_max:g} rad/s)"
        lines += ["", title, "", "The same chains rerun with limits no follower reaches, to see whether "
                  "the law itself or the env's w_max = 2 rad/s bounds what is passed down the chain.", ""]
        lines += apply(wide, [
            ("controller", lambda r: f"`{r['controller']}`"), ("geometry", lambda r: r["geometry"]),
            ("i", lambda r: str(r["follower"])),
            ("max abs w_f (rad/s)", lambda r: fmt(r["max_abs_w"], 2)),
            ("ratio", lambda r: fmt(r["amp_max_abs_w"], 2)),
            (f"peak e, t >= {settings.settle:g} s (m)", lambda r: fmt(r["peak"])),
            ("ratio", lambda r: fmt(r["amp_peak"], 2)),
            ("min v_f (m/s)", lambda r: fmt(r["min_v"], 2)), ("end", lambda r: r["end_reason"]),
        ])
    lines += ["", "## Findings", "", *findings(records, summary), *wide_findings(settings, wide or []), "",
              "## Figures", ""]
    for caption, name in figures.items():
        lines += [f"{caption}", "", f"![{caption}]({name})", ""]
    return "\n".join(lines).rstrip() + "\n"


def findings(records: list[dict], summary: list[dict]) -> list[str]:
    from agents.paper.claims.report import by, join

    out = []
    for spec in dict.fromkeys(r["controller"] for r in summary):
        rows = by(summary, controller=spec)
        parts = []
        for row in rows:
            rs = by(records, controller=spec, geometry=row["geometry"])
            lost = [r for r in rs if r["end_reason"] != "truncated"]
            verdict = "string stable" if row["string_stable"] else "amplifies"
            parts.append(
                f"{row['geometry']}: {verdict} (largest ratio {row['max_amp_peak']:.2f}, follower "
                f"{len(rs)} / follower 1 = {row['last_over_first_peak']:.2f}"
                + ("; " + join([f"follower {r['follower']} {r['end_reason']}" for r in lost]) if lost else "")
                + ")"
            )
        rs = by(records, controller=spec)
        n = max(r["follower"] for r in rs)
        sat = max(rs, key=lambda r: r["w_saturated"])
        parents = [r for r in rs if r["follower"] < n]  # followers that someone else follows
        back = min(parents, key=lambda r: r["min_v"]) if parents else None
        text = (f"- `{spec}`: " + "; ".join(parts) + f". Turn rate at w_max in up to "
                f"{100 * sat['w_saturated']:.1f}% of the steps (follower {sat['follower']}, "
                f"{sat['geometry']})")
        if back is not None:
            text += (f"; slowest speed of a follower that is itself followed {back['min_v']:.2f} m/s "
                     f"(follower {back['follower']}, {back['geometry']})")
            if back["min_v"] < 0:
                text += (": it drives backwards, and the internal dynamics of the follower behind it "
                         "are stable only for v_parent * delta > 0 (ERRATA)")
        out.append(text + ".")
    return out


def settings_geometry(wide: list[dict], spec: str) -> str:
    """The first geometry of ``spec``'s wide-limits records."""
    return next(r["geometry"] for r in wide if r["controller"] == spec)


def wide_findings(settings: StringSettings, wide: list[dict]) -> list[str]:
    """One line per (controller, geometry) of the wide-limits rerun."""
    from agents.paper.claims.report import by

    out = []
    for spec in dict.fromkeys(r["controller"] for r in wide):
        parts = []
        for geometry, _ in settings.geometries:
            rs = by(wide, controller=spec, geometry=geometry)
            if not rs:
                continue
            lost = [r for r in rs if r["end_reason"] not in ("truncated", "parent_lost")]
            growth = turn_rate_growth(rs, settings.wide_limits[1])
            parts.append(
                f"{geometry}: peak turn rate per link {_growth_text(growth)} (follower 1 "
                f"{rs[0]['max_abs_w']:.2f} rad/s, follower {len(growth) + 1} "
                f"{rs[len(growth)]['max_abs_w']:.1f} rad/s"
                + (", at the wide limit" if growth and growth[-1][1] else "") + ")"
                + (", " + ", ".join(f"follower {r['follower']} {r['end_reason']}" for r in lost) if lost else
                   ", no follower lost"))
        v_max, w_max = settings.wide_limits
        out.append(f"- `{spec}` without effective limits (v_max = {v_max:g}, w_max = {w_max:g}): "
                   + "; ".join(parts) + ". The amplification measured above at the env's limits is capped by "
                   "w_max = 2 rad/s, not bounded by the law: without that cap the peak turn rate multiplies "
                   "down the chain.")
    return out


def verdict(records: list[dict], summary: list[dict], page: str, figures: list[str],
            wide: list[dict] | None = None, w_limit: float = math.inf):
    from agents.paper.claims.report import Verdict, by, join

    fl = [r for r in summary if r["controller"].startswith("fl-")]
    fl_stable = [r for r in fl if r["string_stable"]]
    obs = by(summary, controller="observer")
    bits = []
    if fl:
        worst = max(fl, key=lambda r: r["max_amp_peak"])
        bits.append(
            f"controller 1 (`fl-*`): string stable in {len(fl_stable)} of {len(fl)} (variant, geometry) "
            f"cases; follower {worst['n_followers']} / follower 1 peak image error "
            f"{min(r['last_over_first_peak'] for r in fl):.1f}-"
            f"{max(r['last_over_first_peak'] for r in fl):.1f}x, "
            f"largest step ratio {worst['max_amp_peak']:.2f} (`{worst['controller']}`, {worst['geometry']})"
        )
        lost = [r for r in fl if not r["all_survived"]]
        if lost:
            bits[-1] += "; followers lost in " + join([f"`{r['controller']}` {r['geometry']}" for r in lost])
        for spec in dict.fromkeys(r["controller"] for r in wide or []):
            rs = by(wide, controller=spec, geometry=settings_geometry(wide, spec))
            gone = [r for r in rs if r["end_reason"] not in ("truncated", "parent_lost")]
            growth = _growth_text(turn_rate_growth(rs, w_limit))
            bits[-1] += (f"; without actuator limits `{spec}`'s peak turn rate grows {growth} "
                         f"per link ({rs[0]['geometry']})"
                         + (f" and follower {gone[0]['follower']} ends {gone[0]['end_reason']}"
                            if gone else ""))
    if obs:
        bits.append("controller 2 (`observer`, not claimed): " + join([
            f"{r['geometry']} {'string stable' if r['string_stable'] else 'amplifies'} "
            f"(max ratio {r['max_amp_peak']:.2f})" for r in obs]))
    holds = "yes" if fl and len(fl_stable) == len(fl) else ("no" if not fl_stable else "partly")
    n = max(r["follower"] for r in records)
    measured = f"Chain of {n}, paper maneuver, all started on their slots: " + "; ".join(bits) + "."
    return Verdict(
        claim="A string of followers with controller 1 is (exponentially) string stable",
        where="Sec. IV-A", measured=measured, holds=holds, page=page, figures=figures)
