"""Claim 3, domain of attraction: from how far off the slot does each controller get there?

Sec. V: *"via many simulations, we have not been able to cause the linear algorithm to fail. This
leads us to believe that the linear algorithm has a substantial domain of attraction"*; Sec. IV-A:
the navigation function makes controller 1 converge *"for all initial conditions except a set of
measure zero"* (of the output z), keeping the separation inside ``(r_min, r_max)``.

Setup: ``n`` random starts, the same for every controller and maneuver: the leader's image position
``(x1, x2)`` uniform over the whole annulus ``r_min < |p| < r_max`` (uniform in area), the relative
heading ``x3`` uniform in ``[-pi, pi)`` (a follower facing away from its leader included), one
follower, no noise; the leader drives straight, the paper maneuver, and the paper maneuver with its
turn moved to the start (so that the turn meets the initial transient).  Outcomes at the end of the run:

- ``collision`` / ``lost_sight``: the episode terminated (``|p| < r_min`` / ``|p| > r_max``);
- ``success``: it did not, and the final image error ``|p - p*| < threshold``;
- ``not_converged``: it did not terminate, but ended farther than ``threshold`` from the slot.

``fl-none`` cannot reach the slot (without feed-forward its equilibrium is offset from it), so a
second criterion, ``reached_ref``, counts a run as a success when it ended within ``threshold`` of
where the same controller ends from a start exactly on the slot (``x3 = 0``); for the controllers
that converge to the slot both criteria coincide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.common.end_reason import end_reason_name
from agents.common.paper import CONVERGED, PAPER_SLOT, SEC5_DT, SEC5_SECONDS
from agents.paper.claims.rollout import CONTROLLERS, Group, env_keywords, simulate
from vfl_env.sim.config import make_config
from vfl_env.sim.maneuvers import Paper, Straight

__all__ = ["AttractionSettings", "random_starts", "attraction_records", "attraction_summary",
           "OUTCOMES", "HEADING_BINS"]

OUTCOMES = ("success", "not_converged", "collision", "lost_sight")
#: |x3| bins of the summary (rad)
HEADING_BINS = (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4, math.pi)


@dataclass(frozen=True)
class AttractionSettings:
    """Settings of the domain-of-attraction experiment (units: m, rad, s)."""

    n_starts: int = 200
    seed: int = 2003
    dt: float = SEC5_DT
    seconds: float = SEC5_SECONDS
    slot: tuple[float, float] = PAPER_SLOT
    maneuvers: tuple[tuple[str, Any], ...] = (
        ("straight", Straight()), ("paper", Paper()),
        ("paper, turn on [0, 5) s", Paper(turn_start=0.0, turn_end=5.0)))
    interior: tuple[float, float] = (1.0, 3.5)
    immediate: float = 0.5
    threshold: float = CONVERGED
    controllers: tuple[str, ...] = CONTROLLERS

    @classmethod
    def quick(cls) -> AttractionSettings:
        return cls(n_starts=12, dt=0.05, seconds=10.0, maneuvers=(("straight", Straight()),))

    @property
    def steps(self) -> int:
        return max(1, round(self.seconds / self.dt))

    def describe(self, r_min: float, r_max: float) -> str:
        return (
            f"{self.n_starts} starts drawn once (`numpy.random.default_rng({self.seed})`): (x1, x2) "
            f"uniform in area over the annulus {r_min:g} < r < {r_max:g} (r = sqrt(U(r_min^2, "
            f"r_max^2)), polar angle U[-pi, pi)), x3 ~ U[-pi, pi); the same starts for every "
            f"controller and maneuver ({', '.join(f'`{m!r}`' for _, m in self.maneuvers)}). "
            f"Slot {self.slot}, dt = {self.dt:g} s, {self.seconds:g} s, no noise, "
            f"env defaults otherwise (delta = 0.2, v_max = w_max = 2). Success: no collision "
            f"(r < r_min) or loss of sight (r > r_max) in {self.seconds:g} s and final image error "
            f"< {100 * self.threshold:g} cm."
        )


def random_starts(n: int, r_min: float, r_max: float, seed: int) -> np.ndarray:
    """``(n, 3)`` starts ``(x1, x2, x3)``: uniform in area over the open annulus, ``x3`` uniform."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(r_min**2, r_max**2, n))
    angle = rng.uniform(-np.pi, np.pi, n)
    x3 = rng.uniform(-np.pi, np.pi, n)
    r = np.clip(r, np.nextafter(r_min, np.inf), np.nextafter(r_max, -np.inf))
    return np.stack([r * np.cos(angle), r * np.sin(angle), x3], axis=-1)


def attraction_records(settings: AttractionSettings, progress: Any = None,
                       starts: np.ndarray | None = None) -> list[dict[str, Any]]:
    """One record per (controller, maneuver, start).  ``starts`` ``(n, 3)`` overrides the random
    ones (metres and radians)."""
    s = settings
    base = make_config(desired=s.slot)
    if starts is None:
        starts = random_starts(s.n_starts, base.r_min * base.zeta, base.r_max * base.zeta, s.seed)
    starts = np.asarray(starts, dtype=float)
    n = len(starts)
    ref = np.array([s.slot[0] * base.zeta, s.slot[1] * base.zeta, 0.0])
    records = []
    for spec in s.controllers:
        groups = []
        for _, maneuver in s.maneuvers:
            config = make_config(maneuver=maneuver, desired=s.slot, dt=s.dt, max_steps=s.steps,
                                 noise_std=0.0, **env_keywords(spec))
            groups.append(Group(config, np.vstack([starts, ref]), list(range(n + 1))))
        runs = simulate(spec, groups, s.steps, progress)
        for (maneuver, _), run in zip(s.maneuvers, runs):
            p_end = run.image_position()[-1, :, 0]  # (n + 1, 2), NaN where ended
            p_ref = p_end[n]
            for i in range(n):
                reason = end_reason_name(run.end_reason[i, 0], lasted="truncated")
                final = float(run.error[-1, i, 0])
                if reason != "truncated":
                    outcome = reason if reason in OUTCOMES else "lost_sight"
                elif final < s.threshold:
                    outcome = "success"
                else:
                    outcome = "not_converged"
                x1, x2, x3 = starts[i]
                records.append({
                    "claim": "attraction", "controller": spec, "maneuver": maneuver, "start": i,
                    "x1": float(x1), "x2": float(x2), "x3": float(x3), "r": float(math.hypot(x1, x2)),
                    "outcome": outcome, "success": outcome == "success",
                    "reached_ref": reason == "truncated"
                    and float(np.linalg.norm(p_end[i] - p_ref)) < s.threshold,
                    "final": final, "end_time": float(run.end_step[i, 0] * s.dt),
                })
    return records


def _rate(rows: list[dict], key: str) -> float:
    return sum(bool(r[key]) for r in rows) / len(rows) if rows else math.nan


def attraction_summary(records: list[dict[str, Any]], interior: tuple[float, float] = (1.0, 3.5),
                       immediate: float = 0.5) -> list[dict[str, Any]]:
    """Per (controller, maneuver): counts of each outcome, success rates, success by |x3| bin, the
    success rate of the starts with ``interior[0] <= r <= interior[1]`` (away from the annulus'
    edges) and the number of runs that ended within ``immediate`` seconds."""
    rows = []
    keys = list(dict.fromkeys((r["controller"], r["maneuver"]) for r in records))
    for spec, maneuver in keys:
        rs = [r for r in records if r["controller"] == spec and r["maneuver"] == maneuver]
        row: dict[str, Any] = {"controller": spec, "maneuver": maneuver, "starts": len(rs)}
        for o in OUTCOMES:
            row[o] = sum(r["outcome"] == o for r in rs)
        row["success_rate"] = row["success"] / len(rs)
        row["reached_ref_rate"] = sum(r["reached_ref"] for r in rs) / len(rs)
        inner = [r for r in rs if interior[0] <= r["r"] <= interior[1]]
        row["n_interior"] = len(inner)
        row["success_interior"] = _rate(inner, "success")
        row["reached_ref_interior"] = _rate(inner, "reached_ref")
        row["ended_within_immediate"] = sum(r["outcome"] in ("collision", "lost_sight")
                                            and r["end_time"] <= immediate for r in rs)
        for k, (lo, hi) in enumerate(zip(HEADING_BINS[:-1], HEADING_BINS[1:])):
            last = k == len(HEADING_BINS) - 2
            sel = [r for r in rs if lo <= abs(r["x3"]) < hi or (last and abs(r["x3"]) == hi)]
            row[f"success_x3_bin{k}"] = _rate(sel, "success")
            row[f"reached_ref_x3_bin{k}"] = _rate(sel, "reached_ref")
            row[f"n_x3_bin{k}"] = len(sel)
        rows.append(row)
    return rows


# ----------------------------------------------------------------------------------------- report
def markdown(settings: AttractionSettings, records: list[dict], summary: list[dict],
             figures: dict[str, str]) -> str:
    from agents.paper.claims.report import HEADER_NOTE, apply, fmt, pct
    from vfl_env.sim.config import make_config

    c = make_config()
    bins = [f"{lo / math.pi:.2g}pi-{hi / math.pi:.2g}pi"
            for lo, hi in zip(HEADING_BINS[:-1], HEADING_BINS[1:])]
    lo, hi = settings.interior
    lines = [
        "# Claim 3: domain of attraction", "", HEADER_NOTE, "",
        "> *\"via many simulations, we have not been able to cause the linear algorithm to fail. This "
        "leads us to believe that the linear algorithm has a substantial domain of attraction\"* (Sec. V); "
        "controller 1's navigation function converges *\"for all initial conditions except a set of "
        "measure zero\"* (Sec. IV-A).", "",
        "## Setup", "", settings.describe(c.r_min * c.zeta, c.r_max * c.zeta), "",
        f"Outcomes: `success` (reached the slot), `not converged` (no termination, final error >= "
        f"{100 * settings.threshold:g} cm), `collision`, `lost sight`. `fl-none` has no equilibrium at the "
        "slot (without feed-forward it settles at an offset), so the column *own equilibrium* counts "
        "runs that ended within the same threshold of where that controller ends from a start exactly "
        f"on the slot. *Interior*: starts with {lo:g} <= r <= {hi:g} m, away from the annulus' edges, where "
        f"a start can be lost before any controller could act; *ended <= {settings.immediate:g} s*: "
        "terminations within that time.", "",
        "## Success rates", "",
    ]
    lines += apply(summary, [
        ("controller", lambda r: f"`{r['controller']}`"), ("maneuver", lambda r: r["maneuver"]),
        ("success", lambda r: f"**{pct(r['success_rate'])}** ({r['success']}/{r['starts']})"),
        ("not converged", lambda r: str(r["not_converged"])), ("collision", lambda r: str(r["collision"])),
        ("lost sight", lambda r: str(r["lost_sight"])),
        (f"ended <= {settings.immediate:g} s", lambda r: str(r["ended_within_immediate"])),
        ("own equilibrium", lambda r: pct(r["reached_ref_rate"])),
        ("success, interior (n)", lambda r: f"{pct(r['success_interior'])} ({r['n_interior']})"),
        *[(f"success, abs x3 in {b}", lambda r, k=k: f"{pct(r[f'success_x3_bin{k}'])} ({r[f'n_x3_bin{k}']})")
          for k, b in enumerate(bins)],
    ])
    first = settings.maneuvers[0][0]
    failed = [r for r in records if r["maneuver"] == first and r["outcome"] in ("collision", "lost_sight")]
    lines += ["", "## Findings", "", *findings(records, summary, settings), "",
              f"<details><summary>Every start that ended early, maneuver `{first}` ({len(failed)} runs)"
              "</summary>", ""]
    lines += apply(sorted(failed, key=lambda r: (r["controller"], r["r"])), [
        ("controller", lambda r: f"`{r['controller']}`"), ("start", lambda r: str(r["start"])),
        ("x1 (m)", lambda r: fmt(r["x1"], 2)), ("x2 (m)", lambda r: fmt(r["x2"], 2)),
        ("r (m)", lambda r: fmt(r["r"], 2)), ("x3 (rad)", lambda r: fmt(r["x3"], 2)),
        ("outcome", lambda r: r["outcome"]), ("at t (s)", lambda r: fmt(r["end_time"], 2)),
    ])
    lines += ["", "</details>", "", "## Figures", ""]
    for caption, name in figures.items():
        lines += [caption, "", f"![{caption}]({name})", ""]
    return "\n".join(lines).rstrip() + "\n"


def findings(records: list[dict], summary: list[dict], settings: AttractionSettings) -> list[str]:
    from agents.paper.claims.report import by, pct

    out = []
    first = settings.maneuvers[0][0]
    for spec in dict.fromkeys(r["controller"] for r in summary):
        rows = by(summary, controller=spec)
        row = by(rows, maneuver=first)[0]
        fails = [r for r in by(records, controller=spec, maneuver=first)
                 if r["outcome"] in ("collision", "lost_sight")]
        lo, hi = settings.interior
        inner = [r for r in fails if lo <= r["r"] <= hi]
        rates = ", ".join(f"{r['maneuver']} {pct(r['success_rate'])}" for r in rows)
        key = "reached_ref_rate" if spec == "fl-none" else "success_rate"
        out.append(
            f"- `{spec}`: {pct(row[key])} "
            + ("reach their own (offset) equilibrium" if spec == "fl-none" else "succeed")
            + f" ({rates} reach the slot); {len(fails)} of {row['starts']} ended early with `{first}`, "
            f"{row['ended_within_immediate']} of them within {settings.immediate:g} s, "
            f"{len(inner)} from interior starts ({lo:g} <= r <= {hi:g} m)"
            + (": " + ", ".join(f"(x1, x2, x3) = ({r['x1']:+.2f}, {r['x2']:+.2f}, {r['x3']:+.2f}) "
                                f"{r['outcome']} at {r['end_time']:.1f} s" for r in inner[:6])
               + (" ..." if len(inner) > 6 else "") if inner else "")
            + "."
        )
    return out


def _span(rates: list[float]) -> str:
    from agents.paper.claims.report import pct

    lo, hi = min(rates), max(rates)
    return pct(lo) if lo == hi else f"{pct(lo)}-{pct(hi)}"


def verdict(records: list[dict], summary: list[dict], settings: AttractionSettings, page: str,
            figures: list[str]):
    from agents.paper.claims.report import Verdict, by, pct

    obs = by(summary, controller="observer")
    fl = [r for r in summary if r["controller"] in ("fl-full", "fl-speed")]
    bits = []
    if obs:
        worst = min(obs, key=lambda r: r["success_rate"])
        fails = sum(r["collision"] + r["lost_sight"] + r["not_converged"] for r in obs)
        lo, hi = settings.interior
        inner = [r for r in records if r["controller"] == "observer" and r["maneuver"] == worst["maneuver"]
                 and not r["success"] and lo <= r["r"] <= hi]
        bits.append(
            f"the linear observer controller fails from {worst['starts'] - worst['success']} of "
            f"{worst['starts']} starts with `{worst['maneuver']}` ({worst['collision']} collisions, "
            f"{worst['lost_sight']} losses of sight, {worst['not_converged']} not converged; success "
            + ", ".join(f"{r['maneuver']} {pct(r['success_rate'])}" for r in obs)
            + f"), {len(inner)} of them from interior starts ({lo:g} <= r <= {hi:g} m; success there "
            f"{pct(worst['success_interior'])}): a large domain, but not one it cannot be made to leave"
        )
        holds = "no" if fails else "yes"
    else:
        holds = "n/a"
    if fl:
        lo, hi = settings.interior
        fails = [r for r in records if r["controller"] in ("fl-full", "fl-speed")
                 and r["outcome"] in ("collision", "lost_sight")]
        inner = [r for r in fails if lo <= r["r"] <= hi]
        bits.append("controller 1 with feed-forward succeeds from " + ", ".join(
            f"{_span([r['success_rate'] for r in by(fl, controller=spec)])} (`{spec}`)"
            for spec in dict.fromkeys(r["controller"] for r in fl))
            + f" ({len(inner)} of its {len(fails)} early ends from interior starts, "
              f"{sum(r['end_time'] <= settings.immediate for r in fails)} within {settings.immediate:g} s)")
    return Verdict(
        claim="\"we have not been able to cause the linear algorithm to fail\"; it \"has a substantial "
              "domain of attraction\"",
        where="Sec. V", holds=holds, page=page, figures=figures,
        measured=f"{settings.n_starts} random starts over the whole annulus, any heading: "
                 + "; ".join(bits) + ".")
