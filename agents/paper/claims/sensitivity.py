"""Claim 4, sensitivity to pixel noise and to the sampling period.

Sec. IV-A: estimating the leader's velocity from images is *"sensitive to noisy vision-based
measurements"*, which motivates the variant without feed-forward and the observer; the paper
reports no noise or sampling study itself.  ERRATA: a design on the printed ``B`` has a lightly
damped mode that a 100 Hz zero-order hold destabilises.

Setup: one follower started exactly on its slot, the paper maneuver, Gaussian noise of ``noise_std``
pixels on each marker of the raw panoramic image (``focal_px = 200`` px per calibrated unit), the
control period ``dt`` (every action held for ``dt``; the observer is designed for that ``dt``).
Noise levels are swept at ``base_dt``; the periods at the noise levels ``dt_noise``; a few seeds
(independent noise) each.  Per run: ``rms`` = RMS image error over ``window`` (after the turn has
been recovered from: the steady state), ``peak_turn`` = max error during the turn, and whether the
episode ended early.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.benchmark.metrics import peak, rms
from agents.common.end_reason import end_reason_name
from agents.common.paper import PAPER_SLOT, SEC5_DT, SEC5_SECONDS
from agents.paper.claims.rollout import CONTROLLERS, Group, env_keywords, simulate
from vfl_env.sim.config import make_config
from vfl_env.sim.maneuvers import Paper

__all__ = ["SensitivitySettings", "sensitivity_records", "sensitivity_summary"]


@dataclass(frozen=True)
class SensitivitySettings:
    """Settings of the noise and sampling sweeps (units: px, s, m)."""

    noise_levels: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 4.0)
    dts: tuple[float, ...] = (0.005, 0.01, 0.02, 0.05, 0.1)
    base_dt: float = SEC5_DT
    dt_noise: tuple[float, ...] = (0.0, 1.0)
    seeds: int = 4
    seconds: float = SEC5_SECONDS
    window: tuple[float, float] = (20.0, 30.0)
    maneuver: Paper = field(default_factory=Paper)
    slot: tuple[float, float] = PAPER_SLOT
    controllers: tuple[str, ...] = CONTROLLERS

    @classmethod
    def quick(cls) -> SensitivitySettings:
        return cls(noise_levels=(0.0, 2.0), dts=(0.05, 0.1), base_dt=0.05, dt_noise=(0.0,), seeds=2,
                   seconds=8.0, window=(6.0, 8.0), maneuver=Paper(turn_start=2.0, turn_end=4.0))

    def grid(self) -> dict[float, tuple[float, ...]]:
        """``dt -> noise levels`` run at that period."""
        out: dict[float, list[float]] = {}
        for dt in sorted(set(self.dts) | {self.base_dt}):
            levels = set(self.dt_noise) if dt in self.dts else set()
            if dt == self.base_dt:
                levels |= set(self.noise_levels)
            out[dt] = sorted(levels)
        return {dt: tuple(v) for dt, v in out.items() if v}

    def steps(self, dt: float) -> int:
        return max(1, round(self.seconds / dt))

    def total_steps(self) -> int:
        return sum(self.steps(dt) for dt in self.grid()) * len(self.controllers)

    def describe(self) -> str:
        m = self.maneuver
        return (
            f"Paper(speed={m.speed:g}, turn_rate={m.turn_rate:g}, turn on [{m.turn_start:g}, "
            f"{m.turn_end:g}) s), {self.seconds:g} s, slot {self.slot}, start exactly on the slot. "
            f"Noise sweep: noise_std in {list(self.noise_levels)} px at dt = {self.base_dt:g} s. "
            f"Sampling sweep: dt in {list(self.dts)} s at noise_std in {list(self.dt_noise)} px. "
            f"Seeds 0..{self.seeds - 1} per point (independent noise). RMS over "
            f"[{self.window[0]:g}, {self.window[1]:g}] s; peak over the turn."
        )


def sensitivity_records(settings: SensitivitySettings, progress: Any = None) -> list[dict[str, Any]]:
    """One record per (controller, dt, noise level, seed)."""
    s = settings
    t0, t1 = s.maneuver.turn_start, s.maneuver.turn_end
    records = []
    for spec in s.controllers:
        for dt, levels in s.grid().items():
            steps = s.steps(dt)
            groups = []
            for noise in levels:
                config = make_config(maneuver=s.maneuver, desired=s.slot, dt=dt, max_steps=steps,
                                     noise_std=noise, **env_keywords(spec))
                start = np.tile([s.slot[0] * config.zeta, s.slot[1] * config.zeta, 0.0], (s.seeds, 1))
                groups.append(Group(config, start, list(range(s.seeds))))
            runs = simulate(spec, groups, steps, progress)
            for noise, run in zip(levels, runs):
                for seed in range(s.seeds):
                    e = run.error[:, seed, 0]
                    ok = ~np.isnan(e)
                    reason = end_reason_name(run.end_reason[seed, 0], lasted="truncated")
                    records.append({
                        "claim": "sensitivity", "controller": spec, "dt": dt, "noise_std": noise,
                        "seed": seed,
                        "rms": rms(run.t[ok], e[ok], *s.window) if reason == "truncated" else math.nan,
                        "peak_turn": peak(run.t[ok], e[ok], t0, t1),
                        "end_reason": reason,
                        "end_time": float(run.end_step[seed, 0] * dt),
                    })
    return records


def sensitivity_summary(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (controller, dt, noise): mean and max RMS over the seeds that lasted, mean turn peak,
    and how many seeds ended early."""
    rows = []
    keys = list(dict.fromkeys((r["controller"], r["dt"], r["noise_std"]) for r in records))
    for spec, dt, noise in keys:
        rs = [r for r in records if (r["controller"], r["dt"], r["noise_std"]) == (spec, dt, noise)]
        vals = [r["rms"] for r in rs if not math.isnan(r["rms"])]
        rows.append({
            "controller": spec, "dt": dt, "noise_std": noise, "seeds": len(rs),
            "ended_early": sum(r["end_reason"] != "truncated" for r in rs),
            "rms_mean": float(np.mean(vals)) if vals else math.nan,
            "rms_max": float(np.max(vals)) if vals else math.nan,
            "peak_turn_mean": float(np.nanmean([r["peak_turn"] for r in rs])),
        })
    return rows


# ----------------------------------------------------------------------------------------- report
def markdown(settings: SensitivitySettings, records: list[dict], summary: list[dict],
             figures: dict[str, str]) -> str:
    from agents.paper.claims.report import HEADER_NOTE, by, table

    specs = list(dict.fromkeys(r["controller"] for r in summary))
    head = [f"`{s}`" for s in specs]

    def cell(row: dict | None, key: str = "rms_mean", extra: str | None = "rms_max") -> str:
        if row is None:
            return "-"
        out = f"{row[key]:.4f}" + (f" ({row[extra]:.4f})" if extra else "")
        return out + (f" **{row['ended_early']}/{row['seeds']} ended**" if row["ended_early"] else "")

    def one(**match):
        rows = by(summary, **match)
        return rows[0] if rows else None

    w0, w1 = settings.window
    lines = [
        "# Claim 4: sensitivity to pixel noise and to the sampling period", "", HEADER_NOTE, "",
        "> *\"the above mentioned approaches to estimating the feedforward term due to the leader speed "
        "are sensitive to noisy vision-based measurements\"* (Sec. IV-A). The paper reports no noise or "
        "sampling-rate study; this page measures both for every controller.", "",
        "## Setup", "", settings.describe(), "",
        f"RMS of the exact image error over [{w0:g}, {w1:g}] s (the turn is over; with no noise this is "
        "what is left of the turn's transient), mean over the seeds (max in parentheses); `fl-full` and "
        "`fl-speed` coincide there, since the leader's velocity is then exactly (s, 0). The noise is on the "
        "raw panoramic image, so in the unwarped image plane it grows with the separation.", "",
        f"## (a) Pixel noise at dt = {settings.base_dt:g} s: steady RMS (max over seeds), m", "",
    ]
    lines += table(["noise std (px)"] + head,
                   [[f"{n:g}"] + [cell(one(controller=s, dt=settings.base_dt, noise_std=n)) for s in specs]
                    for n in settings.noise_levels])
    for noise in [n for n in settings.dt_noise if n > 0]:
        lines += ["", f"## (b) Control period at {noise:g} px noise: steady RMS (max over seeds), m", ""]
        lines += table(["dt (s)"] + head, [[f"{dt:g}"] + [cell(one(controller=s, dt=dt, noise_std=noise))
                                                           for s in specs] for dt in settings.dts])
    lines += ["", "## (c) Control period, no noise: peak error during the turn, m", ""]
    lines += table(["dt (s)"] + head, [[f"{dt:g}"] + [cell(one(controller=s, dt=dt, noise_std=0.0),
                                                            "peak_turn_mean", None) for s in specs]
                                        for dt in settings.dts])
    lines += ["", "## Findings", "", *findings(summary, settings), "", "## Figures", ""]
    for caption, name in figures.items():
        lines += [caption, "", f"![{caption}]({name})", ""]
    return "\n".join(lines).rstrip() + "\n"


def _slope(summary: list[dict], spec: str, dt: float) -> float:
    """Least-squares slope of log RMS against log noise (1: RMS proportional to the noise)."""
    rows = [r for r in summary if r["controller"] == spec and r["dt"] == dt and r["noise_std"] > 0
            and r["rms_mean"] > 0]
    if len(rows) < 2:
        return math.nan
    x = np.log([r["noise_std"] for r in rows])
    y = np.log([r["rms_mean"] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


def findings(summary: list[dict], settings: SensitivitySettings) -> list[str]:
    from agents.paper.claims.report import by

    out = []
    ended = [r for r in summary if r["ended_early"]]
    out.append(f"- Runs ended early: {sum(r['ended_early'] for r in summary)} of "
               f"{sum(r['seeds'] for r in summary)}"
               + (" (" + ", ".join(f"`{r['controller']}` dt {r['dt']:g} noise {r['noise_std']:g}"
                                   for r in ended) + ")" if ended else "") + ".")
    specs = list(dict.fromkeys(r["controller"] for r in summary))
    ref = 1.0 if 1.0 in settings.noise_levels else max(settings.noise_levels)
    base = {s: by(summary, controller=s, dt=settings.base_dt, noise_std=ref) for s in specs}
    for spec in specs:
        clean = by(summary, controller=spec, dt=settings.base_dt, noise_std=0.0)
        noisy = base[spec]
        if not noisy:
            continue
        dts = sorted(by(summary, controller=spec, noise_std=ref), key=lambda r: r["dt"])
        text = (f"- `{spec}`: steady RMS {noisy[0]['rms_mean']:.4f} m at {ref:g} px"
                + (f" ({clean[0]['rms_mean']:.4f} m without noise)" if clean else "")
                + f", log-log slope against the noise {_slope(summary, spec, settings.base_dt):.2f}")
        if len(dts) > 1:
            text += (f"; at {ref:g} px it goes from {dts[0]['rms_mean']:.4f} m at dt = {dts[0]['dt']:g} s "
                     f"to {dts[-1]['rms_mean']:.4f} m at dt = {dts[-1]['dt']:g} s")
        out.append(text + ".")
    if "observer" in base and base["observer"] and any(s.startswith("fl-") for s in specs):
        fl = [s for s in specs if s.startswith("fl-") and s != "fl-none" and base[s]]
        if fl:
            ratio = base[fl[0]][0]["rms_mean"] / base["observer"][0]["rms_mean"]
            out.append(f"- At {ref:g} px and dt = {settings.base_dt:g} s, controller 1 (`{fl[0]}`) has "
                       f"{ratio:.0f}x the observer's steady RMS: it feeds every noisy measurement (and the "
                       "noisy marker orientation phi in its bearing) straight into the command, while the "
                       "observer filters the position through its model.")
    return out


def verdict(summary: list[dict], settings: SensitivitySettings, page: str, figures: list[str]):
    from agents.paper.claims.report import Verdict, by

    ended = sum(r["ended_early"] for r in summary)
    specs = list(dict.fromkeys(r["controller"] for r in summary))
    ref = 1.0 if 1.0 in settings.noise_levels else max(settings.noise_levels)
    parts = []
    for spec in specs:
        row = by(summary, controller=spec, dt=settings.base_dt, noise_std=ref)
        if row:
            parts.append(f"`{spec}` {row[0]['rms_mean']:.3f} m")
    top = max(settings.noise_levels)
    slopes = [_slope(summary, s, settings.base_dt) for s in specs if s != "fl-none"]
    slopes = [x for x in slopes if not math.isnan(x)]
    trend = []
    for spec in specs:
        rows = sorted(by(summary, controller=spec, noise_std=ref), key=lambda r: r["dt"])
        if len(rows) > 1 and spec != "fl-full":
            trend.append(f"`{spec}` {rows[0]['rms_mean']:.3f} -> {rows[-1]['rms_mean']:.3f} m")
    return Verdict(
        claim="(no quantitative claim) vision-based estimates are \"sensitive to noisy vision-based "
              "measurements\"",
        where="Sec. IV-A", holds="n/a", page=page, figures=figures,
        measured=(f"steady RMS at {ref:g} px, dt = {settings.base_dt:g} s: " + ", ".join(parts)
                  + (f"; log-log slope of RMS against noise {min(slopes):.2f}-{max(slopes):.2f} "
                     "(fl-none's offset aside)" if slopes else "")
                  + (f"; from dt = {min(settings.dts):g} to {max(settings.dts):g} s at {ref:g} px: "
                     + ", ".join(trend) if trend else "")
                  + f"; {ended} of {sum(r['seeds'] for r in summary)} runs ended early (up to {top:g} px, "
                  f"dt up to {max(settings.dts):g} s). Controller 1 is the noise-sensitive one, with the "
                  "leader's velocity known or not."))
