"""Claim 2, leader-to-formation stability (LFS): how the error bound grows with the leader's input.

Sec. IV-A: without feed-forward (``u = F^-1 u~``, eq. 24) *"the disturbance term is bounded ... the
controller renders the system Leader-to-Formation stable"*: the error stays within a bound that
grows with the leader's velocity ``d = (v_l, w_l)``; with the leader's velocity known it
*"inherits asymptotic convergence"*.  Sec. IV-B: for the observer-based linear controller, with the
leader's *acceleration* bounded, *"local LFS ... is inherited directly from the BIBO stability"*.

Setup: one follower started exactly on its slot (x3 = 0), no noise; all maneuvers of a controller
run as one batch (:class:`~agents.paper.claims.rollout.Mixture`, one env each):

- ``paper``: the Sec. V maneuver with the turn rate swept (a step in ``w_l``: unbounded acceleration);
- ``circle``: a steady turn at the same rates (zero acceleration; the steady error is the mean over
  the last 5 s);
- ``stop_and_go``: straight, speed between 1 and 0.2 m/s with the period swept (bounded ``v_l'``);
- ``random``: smooth random speed and turn rate (``RandomManeuver``) with ``max_frequency`` swept,
  several seeds each (bounded ``v_l'`` and ``w_l'``).

Per run: ``bound`` = max image error over ``t >= settle`` (after the initial transient), ``final``
error, ``steady`` = mean error over the last 5 s, the same for the slot error in the leader's
frame (:func:`~agents.paper.claims.rollout.slot_error`, what controller 1 regulates), the leader's actual
peak ``|v_l|, |w_l|``, its peak ``|v_l'|, |w_l'|`` (finite differences of its commands; a step in
``w_l`` shows as ``|jump| / dt``) and the peak of eq. 26's disturbance ``a = (v_l' + v_l - s,
w_l' + w_l)``, the "leader acceleration" of the paper's leader model (a leader driving at
``v_l != s`` or turning steadily is a constant ``a != 0`` there; the default observer's random-walk
model sees ``a = (v_l', w_l')`` instead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.common.end_reason import end_reason_name
from agents.common.paper import PAPER_SLOT, PAPER_TURN, SEC5_DT, SEC5_SECONDS, SETTLE_TIME
from agents.paper.claims.rollout import CONTROLLERS, Group, Mixture, env_keywords, simulate
from vfl_env.sim.config import make_config
from vfl_env.sim.maneuvers import Circle, Paper, RandomManeuver, StopAndGo

__all__ = ["LFSSettings", "lfs_records", "lfs_summary"]


@dataclass(frozen=True)
class LFSSettings:
    """Settings of the LFS sweeps (units: m, rad, s)."""

    dt: float = SEC5_DT
    seconds: float = SEC5_SECONDS
    slot: tuple[float, float] = PAPER_SLOT
    turn_rates: tuple[float, ...] = (-0.6, -0.45, -0.3, -0.2, -0.1, -0.05,
                                     0.05, 0.1, 0.2, 0.3, 0.45, 0.6)
    turn: tuple[float, float] = PAPER_TURN
    periods: tuple[float, ...] = (40.0, 20.0, 10.0, 6.0, 4.0, 3.0)
    min_speed: float = 0.2
    frequencies: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5)
    seeds: int = 6
    settle: float = SETTLE_TIME
    controllers: tuple[str, ...] = CONTROLLERS

    @classmethod
    def quick(cls) -> LFSSettings:
        return cls(dt=0.05, seconds=8.0, turn_rates=(-0.3, 0.3), turn=(2.0, 4.0), periods=(6.0,),
                   frequencies=(0.2,), seeds=2, settle=1.0)

    @property
    def steps(self) -> int:
        return max(1, round(self.seconds / self.dt))

    def maneuvers(self) -> list[tuple[str, str, float, Any]]:
        """``(family, parameter name, value, maneuver)`` of every sweep point."""
        t0, t1 = self.turn
        out = [("paper", "turn_rate", w, Paper(turn_rate=w, turn_start=t0, turn_end=t1))
               for w in self.turn_rates]
        out += [("circle", "turn_rate", w, Circle(turn_rate=w)) for w in self.turn_rates]
        out += [("stop_and_go", "period", p, StopAndGo(speed=1.0, min_speed=self.min_speed, period=p))
                for p in self.periods]
        out += [("random", "max_frequency", f, RandomManeuver(max_frequency=f)) for f in self.frequencies]
        return out

    def describe(self) -> str:
        t0, t1 = self.turn
        return (
            f"dt = {self.dt:g} s, {self.seconds:g} s per run, no image noise, slot {self.slot}, start "
            f"exactly on the slot (x3 = 0), bound = max error over t >= {self.settle:g} s. Maneuvers: "
            f"`Paper(speed=1, turn_rate=w, turn_start={t0:g}, turn_end={t1:g})` and "
            f"`Circle(speed=1, turn_rate=w)` for w in {list(self.turn_rates)} rad/s; "
            f"`StopAndGo(speed=1, min_speed={self.min_speed:g}, period=P)` for P in "
            f"{list(self.periods)} s (peak v_l' = (1 - {self.min_speed:g}) pi / P); "
            f"`RandomManeuver(speed_range=(0.6, 1.4), max_turn_rate=0.5, max_frequency=f)` for f in "
            f"{list(self.frequencies)} Hz, seeds 0..{self.seeds - 1} each. All have nominal speed "
            "s = 1 m/s (the controllers' design speed)."
        )


def _points(settings: LFSSettings) -> tuple[Mixture, list[dict[str, Any]], np.ndarray]:
    sweep = settings.maneuvers()
    mixture = Mixture([m for *_, m in sweep])
    points, params = [], []
    for k, (family, name, value, m) in enumerate(sweep):
        for seed in range(settings.seeds if m.n_params else 1):
            points.append({"family": family, "parameter": name, "value": float(value), "seed": seed})
            params.append(mixture.params(k, np.random.default_rng(seed)))
    return mixture, points, np.array(params)


def _max(x: np.ndarray) -> float:
    return float(np.nanmax(x)) if np.any(~np.isnan(x)) else math.nan


def lfs_records(settings: LFSSettings, progress: Any = None) -> list[dict[str, Any]]:
    """One record per (controller, sweep point)."""
    mixture, points, params = _points(settings)
    b = len(points)
    records = []
    for spec in settings.controllers:
        config = make_config(maneuver=mixture, desired=settings.slot, dt=settings.dt,
                             max_steps=settings.steps, noise_std=0.0, **env_keywords(spec))
        start = np.tile([settings.slot[0] * config.zeta, settings.slot[1] * config.zeta, 0.0], (b, 1))
        run = simulate(spec, [Group(config, start, list(range(b)), params)], settings.steps, progress)[0]
        t, err, slot_err = run.t, run.error[:, :, 0], run.slot_error()[:, :, 0]
        lead = run.parent_velocity[:, :, 0]  # (T, B, 2): the leader's command over each step
        rate = np.diff(lead, axis=0) / settings.dt
        acc = np.abs(rate)
        model = np.abs(rate + lead[1:] - np.array([mixture.nominal_speed, 0.0]))  # eq. 26's a
        after = t >= settings.settle
        last = t >= t[-1] - 5.0
        for j, point in enumerate(points):
            e, es = err[:, j], slot_err[:, j]
            records.append({
                "claim": "lfs", "controller": spec, **point,
                "peak_v_l": float(np.max(np.abs(lead[:, j, 0]))),
                "peak_w_l": float(np.max(np.abs(lead[:, j, 1]))),
                "peak_dv_l": float(np.max(acc[:, j, 0])) if acc.size else 0.0,
                "peak_dw_l": float(np.max(acc[:, j, 1])) if acc.size else 0.0,
                "peak_a1": float(np.max(model[:, j, 0])) if model.size else 0.0,
                "peak_a2": float(np.max(model[:, j, 1])) if model.size else 0.0,
                "bound": _max(e[after]),
                "final": float(e[-1]),
                "steady": float(np.mean(e[last])),
                "bound_slot": _max(es[after]),
                "steady_slot": float(np.mean(es[last])),
                "end_reason": end_reason_name(run.end_reason[j, 0], lasted="truncated"),
            })
    return records


def lfs_summary(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (controller, family): the range of the bound, its growth, and convergence after the
    maneuver (``paper``: final error) or in it (``circle``: steady error)."""
    rows = []
    keys = list(dict.fromkeys((r["controller"], r["family"]) for r in records))
    for spec, family in keys:
        rs = [r for r in records if r["controller"] == spec and r["family"] == family]
        bounds = np.array([r["bound"] for r in rs])
        rows.append({
            "controller": spec, "family": family, "runs": len(rs),
            "ended_early": sum(r["end_reason"] != "truncated" for r in rs),
            "min_bound": float(np.nanmin(bounds)), "max_bound": float(np.nanmax(bounds)),
            "max_final": float(np.nanmax([r["final"] for r in rs])),
            "max_steady": float(np.nanmax([r["steady"] for r in rs])),
        })
    return rows


# ----------------------------------------------------------------------------------------- report
def _cell(r: dict | None, *keys: str, digits: int = 3) -> str:
    from agents.paper.claims.report import fmt

    if r is None:
        return "-"
    first, *rest = keys
    out = fmt(r[first], digits)
    if rest:
        out += " (" + ", ".join(fmt(r[k], digits) for k in rest) + ")"
    return out + ("" if r["end_reason"] == "truncated" else f" **{r['end_reason']}**")


def _one(records: list[dict], **match: Any) -> dict | None:
    from agents.paper.claims.report import by

    rows = by(records, **match)
    return rows[0] if rows else None


def markdown(settings: LFSSettings, records: list[dict], summary: list[dict],
             figures: dict[str, str]) -> str:
    from agents.paper.claims.report import HEADER_NOTE, by, fmt, table

    specs = list(dict.fromkeys(r["controller"] for r in records))
    head = [f"`{s}`" for s in specs]
    lines = [
        "# Claim 2: leader-to-formation stability", "", HEADER_NOTE, "",
        "> *\"Observe (20) and note that the disturbance term is bounded ... Thus, it follows that the "
        "controller renders the system Leader-to-Formation stable\"* (Sec. IV-A, controller 1 without "
        "feed-forward); with the leader's velocity known it *\"inherits asymptotic convergence\"*; for the "
        "observer-based linear controller, with the leader acceleration bounded, *\"local LFS ... is "
        "inherited directly from the bounded-input-bounded-output (BIBO) stability\"* (Sec. IV-B).", "",
        "## Setup", "", settings.describe(), "",
        "`bound` = max image error |p - p\\*| over t >= "
        f"{settings.settle:g} s; `final` = error at the end; `steady` = mean over the last 5 s. The slot "
        "error is the follower's offset from its slot in the leader's frame (controller 1's separation "
        "and bearing, in metres). Eq. 26 models the leader's velocity as x4' = -(x4 - s) + a1, "
        "x5' = -x5 + a2, so its \"acceleration\" is a = (v_l' + v_l - s, w_l' + w_l): a leader slower "
        "than s, or turning steadily, is a constant a != 0 to that model. The `observer` measured here "
        "uses the random-walk leader model by default (`leader_model=\"random_walk\"`: x4' = a1, "
        "x5' = a2), for which a steady turn or speed is a = 0 (`docs/baselines.md`).", "",
        "## (a) Paper maneuver, turn rate swept: bound (final error), m", "",
    ]
    rates = sorted({r["value"] for r in by(records, family="paper")})
    lines += table(["turn rate (rad/s)"] + head,
                   [[f"{w:+g}"] + [_cell(_one(records, controller=s, family="paper", value=w), "bound",
                                         "final") for s in specs] for w in rates])
    lines += ["", "## (b) Steady circle: steady image error (steady slot error), m", ""]
    lines += table(["turn rate (rad/s)"] + head,
                   [[f"{w:+g}"] + [_cell(_one(records, controller=s, family="circle", value=w), "steady",
                                         "steady_slot") for s in specs] for w in rates])
    lines += ["", "## (c) Stop-and-go, period swept: bound (final error), m", ""]
    periods = sorted({r["value"] for r in by(records, family="stop_and_go")}, reverse=True)
    rows = []
    for p in periods:
        ref = _one(records, family="stop_and_go", value=p)
        rows.append([f"{p:g}", fmt(ref["peak_dv_l"]), fmt(math.hypot(ref["peak_a1"], ref["peak_a2"]))]
                    + [_cell(_one(records, controller=s, family="stop_and_go", value=p), "bound", "final")
                       for s in specs])
    lines += table(["period (s)", "peak abs v_l' (m/s^2)", "peak norm a, eq. 26"] + head, rows)
    lines += ["", "## (d) Random smooth maneuvers: mean bound over the seeds (max), m", ""]
    freqs = sorted({r["value"] for r in by(records, family="random")})
    rows = []
    for f in freqs:
        rs = by(records, family="random", value=f, controller=specs[0])
        mean = lambda key, rs=rs: float(np.mean([r[key] for r in rs]))  # noqa: E731
        row = [f"{f:g}", str(len(rs)), fmt(mean("peak_dv_l")), fmt(mean("peak_dw_l")), fmt(mean("peak_w_l"))]
        for s in specs:
            b = [r["bound"] for r in by(records, family="random", value=f, controller=s)]
            rs_s = by(records, family="random", value=f, controller=s)
            lost = sum(r["end_reason"] != "truncated" for r in rs_s)
            row.append(f"{np.mean(b):.3f} ({np.max(b):.3f})" + (f" **{lost} ended**" if lost else ""))
        rows.append(row)
    lines += table(["max_frequency (Hz)", "seeds", "mean peak abs v_l'", "mean peak abs w_l'",
                    "mean peak abs w_l"] + head, rows)
    lines += ["", "## Findings", "", *findings(records, summary), "", "## Figures", ""]
    for caption, name in figures.items():
        lines += [caption, "", f"![{caption}]({name})", ""]
    return "\n".join(lines).rstrip() + "\n"


def _growth(records: list[dict], spec: str, family: str,
            key: str = "bound") -> tuple[float, float, float, float]:
    """``(smallest |w|, its value, largest |w|, its value)`` of ``key`` over a turn-rate sweep
    (the larger of the two signs at each end)."""
    from agents.paper.claims.report import by

    rs = by(records, controller=spec, family=family)
    mags = sorted({abs(r["value"]) for r in rs})
    at = lambda m: max(r[key] for r in rs if abs(r["value"]) == m)  # noqa: E731
    return mags[0], at(mags[0]), mags[-1], at(mags[-1])


def findings(records: list[dict], summary: list[dict]) -> list[str]:
    from agents.paper.claims.report import by

    out = []
    specs = list(dict.fromkeys(r["controller"] for r in records))
    ended = [r for r in records if r["end_reason"] != "truncated"]
    out.append(f"- Runs that ended early (collision / lost sight): {len(ended)} of {len(records)}"
               + (": " + ", ".join(f"`{r['controller']}` {r['family']} {r['value']:g}" for r in ended[:8])
                  if ended else "") + ".")
    for spec in specs:
        w0, b0, w1, b1 = _growth(records, spec, "paper")
        fin = max(r["final"] for r in by(records, controller=spec, family="paper"))
        _, c0, _, c1 = _growth(records, spec, "circle", "steady")
        _, s0, _, s1 = _growth(records, spec, "circle", "steady_slot")
        sg = by(records, controller=spec, family="stop_and_go")
        sg_b = [r["bound"] for r in sg]
        acc = [r["peak_dv_l"] for r in sg]
        line = (f"- `{spec}`: paper-maneuver bound {b0:.3f} m at |w_l| = {w0:g} to {b1:.3f} m at "
                f"{w1:g} rad/s; largest final error after the maneuver {fin:.2g} m; steady-circle image "
                f"error {c0:.3f}-{c1:.3f} m "
                f"(slot error {s0:.3f}-{s1:.3f} m)")
        if sg:
            line += (f"; stop-and-go bound {min(sg_b):.3f}-{max(sg_b):.3f} m for peak |v_l'| "
                     f"{min(acc):.2f}-{max(acc):.2f} m/s^2")
        out.append(line + ".")
    return out


def verdict(records: list[dict], summary: list[dict], page: str, figures: list[str]):
    from agents.paper.claims.report import Verdict, by

    bits, ok = [], True
    ended = [r for r in records if r["end_reason"] != "truncated"]
    if by(records, controller="fl-none"):
        w0, b0, w1, b1 = _growth(records, "fl-none", "paper")
        offset = min(r["final"] for r in by(records, controller="fl-none", family="paper"))
        grows = b1 > b0 if w1 > w0 else None
        ended_none = [r for r in ended if r["controller"] == "fl-none"]
        ok &= bool(grows) and not ended_none
        bits.append(
            f"`fl-none` {'stays bounded in every run' if not ended_none else 'ends early in some runs'}"
            + ("" if grows is None else f", its bound {'grows' if grows else 'does not grow'} with the turn "
               f"rate ({b0:.2f} m at {w0:g} to {b1:.2f} m at {w1:g} rad/s)")
            + f" and never converges (offset {offset:.3f} m even driving straight)")
    if by(records, controller="fl-full"):
        fin = max(r["final"] for r in by(records, controller="fl-full", family="paper"))
        slot = max(r["steady_slot"] for r in by(records, controller="fl-full", family="circle"))
        steady = max(r["steady"] for r in by(records, controller="fl-full", family="circle"))
        sg = max(r["bound"] for r in by(records, controller="fl-full", family="stop_and_go"))
        ok &= fin < 0.01 and slot < 0.01
        bits.append(f"`fl-full` (leader's velocity known) converges in its own output, separation and "
                    f"bearing: slot error <= {slot:.1g} m even in a steady turn, stop-and-go bound "
                    f"{sg:.1g} m, final error after the paper turn {fin:.1g} m; but its *image* error in a "
                    f"steady turn is up to {steady:.2f} m (the follower's heading lags the leader's)")
    conv = []
    for spec in ("fl-speed", "observer"):
        if by(records, controller=spec):
            fin = max(r["final"] for r in by(records, controller=spec, family="paper"))
            steady = max(r["steady"] for r in by(records, controller=spec, family="circle"))
            bound = max(r["bound"] for r in by(records, controller=spec))
            conv.append(f"`{spec}` final {fin:.1g} m after the paper turn, bound <= {bound:.2f} m over "
                        f"every sweep, steady-turn error up to {steady:.2f} m")
            ok &= fin < 0.01 and not [r for r in ended if r["controller"] == spec]
    if conv:
        bits.append("; ".join(conv))
    if by(records, controller="observer", family="stop_and_go"):
        sg = by(records, controller="observer", family="stop_and_go")
        bits.append(f"the observer's stop-and-go bound hardly depends on the leader's acceleration "
                    f"({min(r['bound'] for r in sg):.2f}-{max(r['bound'] for r in sg):.2f} m for peak "
                    f"|v_l'| {min(r['peak_dv_l'] for r in sg):.2f}-{max(r['peak_dv_l'] for r in sg):.2f} "
                    "m/s^2): with its default random-walk leader model a speed different from s is "
                    "estimated, not a disturbance (eq. 26's decaying model would see v_l - s as one)")
    return Verdict(
        claim="Leader-to-formation stability: a bounded error that grows with the leader's input "
              "(controller 1 without feed-forward; controller 2 with bounded leader acceleration), "
              "asymptotic convergence with the leader's velocity known",
        where="Sec. IV-A, IV-B", holds="yes" if ok else "partly", page=page, figures=figures,
        measured="; ".join(bits) + ".")
