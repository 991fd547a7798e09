"""Results of ``vfl evaluate``: the :class:`Benchmark` (records, summary, ranking with confidence
intervals, markdown, CSV, JSON).

The ranking orders policies by their mean RMS image error over every scenario (maneuver x slot) of
a noise level; its 95 % interval is a Student-t interval over seeds of the per-seed means over the
scenarios (every policy meets the same seeds: common random numbers), see
:func:`agents.benchmark.metrics.t_interval`.  JSON writes ``inf`` and ``NaN`` as ``null``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark import metrics
from agents.common.jsonable import jsonable
from agents.common.paths import write_json, write_text
from agents.common.provenance import collect as collect_provenance
from agents.common.text import plural  # noqa: F401  (in __all__: its old home)

#: old name of :func:`agents.common.paths.write_text` (the same function), kept for its users
atomic_write = write_text

__all__ = ["Benchmark", "METRICS", "slot_label", "jsonable", "atomic_write", "plural"]

METRICS = ("rms", "rms_sep", "rms_bearing", "peak", "peak_late", "final", "settling_time", "effort",
           "action_rate", "collision", "lost_sight", "success")


def slot_label(slot) -> str:
    """``(1.5, 1.0)`` -> ``"(1.5, 1)"``: a slot as a scenario label."""
    return f"({float(slot[0]):g}, {float(slot[1]):g})"


def _mean(values) -> float:
    vals = [float(v) for v in values]
    if any(math.isinf(v) for v in vals):
        return math.inf
    vals = [v for v in vals if not math.isnan(v)]
    return float(np.mean(vals)) if vals else math.nan


def _ratio(a: float, b: float) -> float:
    return a / b if b >= 1e-3 and math.isfinite(a) and math.isfinite(b) else math.nan


@dataclass
class Benchmark:
    """Results of :func:`agents.benchmark.harness.run`.

    ``records``: one dict per policy, maneuver, slot, noise level, seed and follower, with the keys
    ``policy`` (its label: the alias or the spec), ``maneuver``, ``slot`` (``"(1.5, 1)"``),
    ``noise_std`` (pixel noise in px, as the env keyword; the human tables call it ``noise (px)``),
    ``seed``, ``follower``, the :data:`METRICS`, ``steps`` and ``end_reason``.  ``series``: time
    series for the plots keyed by ``(policy, maneuver, slot, noise)``.  Tables as lists of dicts:
    :meth:`table` (``summary()``, ``ranking()``, ``pivot(by)``), as DataFrames: :meth:`to_pandas`;
    text: :meth:`markdown`; files: :meth:`write_csv`, :meth:`write_json` (inf and NaN as null),
    :meth:`plot` (returns the PNG paths).
    """

    n_followers: int = 1
    formation: str = "chain"
    settings: dict[str, Any] = field(default_factory=dict)
    records: list[dict[str, Any]] = field(default_factory=list)
    series: dict[tuple[str, str, str, float], dict[str, np.ndarray]] = field(default_factory=dict)
    #: what produced it (:func:`agents.common.provenance.collect`; ``vfl evaluate`` fills in the policy
    #: specs and their file hashes; empty: :meth:`to_dict` records the code, packages and machine)
    provenance: dict[str, Any] = field(default_factory=dict)

    def _distinct(self, key: str) -> list:
        return list(dict.fromkeys(r[key] for r in self.records))

    @property
    def policies(self) -> list[str]:
        return self._distinct("policy")

    @property
    def maneuvers(self) -> list[str]:
        return self._distinct("maneuver")

    @property
    def slots(self) -> list[str]:
        return self._distinct("slot")

    @property
    def noise_levels(self) -> list[float]:
        return self._distinct("noise_std")

    @property
    def seeds(self) -> list[int]:
        return self._distinct("seed")

    def _select(self, **match) -> list[dict[str, Any]]:
        return [r for r in self.records if all(r[k] == v for k, v in match.items())]

    def summary(self) -> list[dict[str, Any]]:
        """One row per (policy, maneuver, slot, noise): metric means over seeds (and followers),
        rates for the booleans; formations add ``peak_f<i>``, per link from a follower to its parent
        follower ``amp_f<i>`` (``peak_f<i> / peak_f<parent>``) and, for a chain, ``amplification`` (last
        over first); a wedge (every follower behind the leader) has no link, so no ratio."""
        rows = []
        for noise in self.noise_levels:
            for slot in self.slots:
                for man in self.maneuvers:
                    for pol in self.policies:
                        recs = self._select(policy=pol, maneuver=man, slot=slot, noise_std=noise)
                        if recs:
                            rows.append(self._row(recs, pol, man, slot, noise))
        return rows

    def _row(self, recs, pol, man, slot, noise) -> dict[str, Any]:
        row = {"policy": pol, "maneuver": man, "slot": slot, "noise_std": noise, "episodes": len(recs)}
        for m in METRICS:
            vals = [r[m] for r in recs]
            row[m] = float(np.mean(vals)) if isinstance(vals[0], (bool, np.bool_)) else _mean(vals)
        if self.n_followers > 1:
            peaks = [_mean([r["peak_late"] for r in recs if r["follower"] == i])
                     for i in range(self.n_followers)]
            for i, p in enumerate(peaks):
                row[f"peak_f{i}"] = p
            for i, parent in self._links():
                row[f"amp_f{i}"] = _ratio(peaks[i], peaks[parent])
            if self._is_chain():
                row["amplification"] = _ratio(peaks[-1], peaks[0])
        return row

    def _parents(self) -> tuple[int, ...]:
        from vfl_env.sim.formation import resolve_parents

        return resolve_parents(self.formation, self.n_followers)

    def _links(self) -> list[tuple[int, int]]:
        """``(follower, parent follower)`` per follower that follows a follower (not the leader)."""
        return [(i, p) for i, p in enumerate(self._parents()) if p >= 0]

    def _is_chain(self) -> bool:
        from vfl_env.sim.formation import resolve_parents

        return self._parents() == resolve_parents("chain", self.n_followers)

    def _per_seed(self, pol: str, noise: float, metric: str) -> list[float]:
        """Per seed, the mean of ``metric`` over every scenario (and follower)."""
        return [_mean([r[metric] for r in self._select(policy=pol, noise_std=noise, seed=s)])
                for s in self.seeds]

    def ranking(self, level: float = 0.95) -> list[dict[str, Any]]:
        """Per noise level, policies ranked by mean RMS over all scenarios, with ``rms_lo``/``rms_hi``
        (t-interval over seeds of the per-seed scenario means, its lower end clipped at 0), the worst
        scenario's mean RMS, the means of the other errors, action rate and effort, and the episodes
        lost."""
        summary = self.summary()
        out = []
        for noise in self.noise_levels:
            rows = []
            for pol in self.policies:
                mean, lo, hi = metrics.t_interval(self._per_seed(pol, noise, "rms"), level)
                lo = max(lo, 0.0) if not math.isnan(lo) else lo  # an RMS is >= 0: the interval too
                scen = [r for r in summary if r["policy"] == pol and r["noise_std"] == noise]
                recs = self._select(policy=pol, noise_std=noise)
                row = {"policy": pol, "noise_std": noise, "rms": mean, "rms_lo": lo, "rms_hi": hi,
                       "worst_rms": max((r["rms"] for r in scen), default=math.nan)}
                for m in ("peak_late", "rms_sep", "rms_bearing", "action_rate", "effort"):
                    row[m] = _mean([r[m] for r in recs])
                row["lost"] = sum(not r["success"] for r in recs)
                row["episodes"] = len(recs)
                rows.append(row)
            rows.sort(key=lambda r: (math.isnan(r["rms"]), r["rms"]))
            for k, r in enumerate(rows, 1):
                r["rank"] = k
            out += rows
        return out

    def pivot(self, by: str, metric: str = "rms") -> list[dict[str, Any]]:
        """Mean ``metric`` per (policy, noise) and ``by`` (``"maneuver"``, ``"slot"`` or ``"scenario"``:
        maneuver @ slot), averaged over the other axis, with the mean over all."""
        if by not in ("maneuver", "slot", "scenario"):
            raise ValueError(f"by must be 'maneuver', 'slot' or 'scenario', got {by!r}")
        summary = self.summary()
        out = []
        for noise in self.noise_levels:
            for pol in self.policies:
                row = {"policy": pol, "noise_std": noise}
                mine = [r for r in summary if r["policy"] == pol and r["noise_std"] == noise]
                for col in self.columns(by):
                    row[col] = _mean([r[metric] for r in mine if _column(r, by) == col])
                row["mean"] = _mean([r[metric] for r in mine])
                out.append(row)
        return out

    def rms_table(self) -> list[dict[str, Any]]:
        """Mean RMS per (policy, noise) and maneuver, averaged over the slots, with the mean over all
        (:meth:`pivot` by maneuver)."""
        return self.pivot("maneuver")

    def columns(self, by: str) -> list[str]:
        if by == "scenario":
            return [f"{m} @ {s}" for s in self.slots for m in self.maneuvers]
        return self.maneuvers if by == "maneuver" else self.slots

    def comparison(self, policy: str, against: list[str] | None = None) -> list[dict[str, Any]]:
        """``policy`` against the best of ``against`` (default: every other policy), per noise level:
        its mean RMS and the best baseline's (the one with the lowest mean), the largest and the mean
        per-scenario ratio to the best baseline *in that scenario*, the scenarios where it is worse
        than that, its action rate over the lowest of ``against``, and its episodes lost."""
        against = [p for p in (against or self.policies) if p != policy]
        missing = [p for p in [policy, *against] if p not in self.policies]
        if missing or not against:
            raise ValueError(f"comparison needs {policy!r} and at least one other policy among "
                             f"{self.policies}; missing {missing or against}")
        summary = self.summary()
        ranking = self.ranking()
        out = []
        for noise in self.noise_levels:
            rank = {r["policy"]: r for r in ranking if r["noise_std"] == noise}
            best = min(against, key=lambda p: rank[p]["rms"])
            ratios, worse = [], []
            for slot in self.slots:
                for man in self.maneuvers:
                    cell = {r["policy"]: r["rms"] for r in summary
                            if r["noise_std"] == noise and r["slot"] == slot and r["maneuver"] == man}
                    base = min(cell[p] for p in against)
                    ratio = cell[policy] / base if base > 0 else math.inf
                    ratios.append(ratio)
                    if ratio > 1:
                        worse.append(f"{man} @ {slot} ({ratio:.2f}x)")
            rates = [rank[p]["action_rate"] for p in against]
            out.append({"policy": policy, "noise_std": noise, "rms": rank[policy]["rms"],
                        "best_baseline": best, "best_rms": rank[best]["rms"],
                        "max_ratio": max(ratios), "mean_ratio": _mean(ratios),
                        "rate_ratio": _ratio(rank[policy]["action_rate"], min(rates)),
                        "lost": rank[policy]["lost"], "worse_in": worse})
        return out

    # --------------------------------------------------------------------------- output
    def markdown(self, full: bool = True, compare: str | None = None,
                 against: list[str] | None = None) -> str:
        """Ranking, RMS by slot and by maneuver, with ``compare`` the :meth:`comparison` of that
        policy (and with ``full`` the summary of every scenario)."""
        seeds = plural(len(self.seeds), "seed")
        n_scen = len(self.slots) * len(self.maneuvers)
        lines = [f"Ranking by mean RMS image error |p - p*| over {plural(n_scen, 'scenario')} "
                 f"({plural(len(self.maneuvers), 'maneuver')} x {plural(len(self.slots), 'slot')}), {seeds}; "
                 "95 % CI: t-interval over seeds (clipped at 0); late peak: mean of the largest error after "
                 f"{self.settings.get('late', 5.0):g} s (the maneuver, not the start); sep: |r - r*|, "
                 "bearing: psi - psi* (rad) in the leader's frame; rate: action rate (1/s); lost: "
                 "episodes that ended early:", ""]
        rows = [{**r, "ci": _ci(r)} for r in self.ranking()]
        lines += _md_table(rows, ["rank", "policy", "noise_std", "rms", "ci", "worst_rms", "peak_late",
                                  "rms_sep", "rms_bearing", "action_rate", "effort", "lost"],
                           {"rms": "mean RMS", "ci": "95 % CI", "worst_rms": "worst scenario",
                            "peak_late": "late peak",
                            "rms_sep": "sep", "rms_bearing": "bearing", "action_rate": "rate"})
        if compare is not None:
            rows = self.comparison(compare, against)
            names = ", ".join(against) if against else "every other policy"
            lines += ["", f"{compare} against the best of {names} (mean RMS; per-scenario ratio to the best "
                      "of them in that scenario; action rate over their lowest):", ""]
            lines += _md_table([{**r, "worse_in": "; ".join(r["worse_in"]) or "none"} for r in rows],
                               ["policy", "noise_std", "rms", "best_baseline", "best_rms", "max_ratio",
                                "mean_ratio", "rate_ratio", "lost", "worse_in"],
                               {"rms": "mean RMS", "best_baseline": "best baseline", "best_rms": "its RMS",
                                "max_ratio": "worst ratio", "mean_ratio": "mean ratio",
                                "rate_ratio": "rate ratio", "worse_in": "scenarios where it is worse"})
        for by in ("slot", "maneuver"):
            other = "maneuvers" if by == "slot" else "slots"
            lines += ["", f"RMS image error by {by} (mean over {seeds} and the {other}):", ""]
            lines += _md_table(self.pivot(by), ["policy", "noise_std", *self.columns(by), "mean"])
        if self.n_followers > 1:
            late = self.settings.get("late", 5.0)
            if self._is_chain():
                head = (f"Chain of {self.n_followers}: late peaks (from {late:g} s) per follower and "
                        "per-link amplification (mean over the scenarios):")
            elif not self._links():
                head = (f"Wedge of {self.n_followers}: late peaks (from {late:g} s) per follower, every one "
                        "behind the leader (no follower follows a follower: no amplification; mean over "
                        "the scenarios):")
            else:
                head = (f"Formation of {self.n_followers} (parents {list(self._parents())}, -1: the leader): "
                        f"late peaks (from {late:g} s) per follower and amplification per link from a "
                        "follower to its parent follower (mean over the scenarios):")
            lines += ["", head, ""]
            lines += _md_table(self.chain_table(), self._chain_cols())
        if full:
            lines += ["", f"All metrics (means over {seeds}; collision, lost_sight and success are "
                      "rates):", ""]
            cols = ["policy", "maneuver", "slot", "noise_std", *METRICS]
            if self.n_followers > 1:
                cols += self._chain_cols()[2:]
            lines += _md_table(self.summary(), cols)
        return "\n".join(lines) + "\n"

    def _chain_cols(self) -> list[str]:
        n = self.n_followers
        return (["policy", "noise_std"] + [f"peak_f{i}" for i in range(n)]
                + [f"amp_f{i}" for i, _ in self._links()] + (["amplification"] if self._is_chain() else []))

    def chain_table(self) -> list[dict[str, Any]]:
        """Per (policy, noise), the chain columns averaged over the scenarios."""
        summary = self.summary()
        out = []
        for noise in self.noise_levels:
            for pol in self.policies:
                mine = [r for r in summary if r["policy"] == pol and r["noise_std"] == noise]
                out.append({"policy": pol, "noise_std": noise,
                            **{c: _mean([r[c] for r in mine]) for c in self._chain_cols()[2:]}})
        return out

    def table(self, name: str = "records") -> list[dict[str, Any]]:
        """One of the tables as a list of dicts: ``records``, ``summary``, ``ranking``,
        ``rms_by_slot``, ``rms_by_maneuver``, ``rms_by_scenario`` (``chain`` for a formation)."""
        tables = {"records": lambda: list(self.records), "summary": self.summary, "ranking": self.ranking,
                  "rms_by_slot": lambda: self.pivot("slot"),
                  "rms_by_maneuver": lambda: self.pivot("maneuver"),
                  "rms_by_scenario": lambda: self.pivot("scenario"), "chain": self.chain_table}
        if name not in tables or (name == "chain" and self.n_followers < 2):
            allowed = [t for t in tables if t != "chain" or self.n_followers > 1]
            raise ValueError(f"table must be one of {allowed}, got {name!r}")
        return tables[name]()

    def to_pandas(self, name: str = "records"):
        """:meth:`table` ``name`` as a pandas DataFrame (needs pandas, which vfl-env does not install)."""
        rows = self.table(name)
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("Benchmark.to_pandas needs pandas (pip install pandas); without it, "
                              f"Benchmark.table({name!r}) gives the same rows as a list of dicts") from exc
        return pd.DataFrame(rows)

    def write_csv(self, path: str | Path, summary: bool = False) -> None:
        """The records (or the summary) as CSV."""
        import io

        rows = self.summary() if summary else self.records
        if not rows:
            raise ValueError("no results to write")
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
        write_text(path, buf.getvalue())

    def to_dict(self) -> dict[str, Any]:
        return jsonable({"n_followers": self.n_followers, "formation": self.formation,
                         "settings": self.settings, "ranking": self.ranking(), "summary": self.summary(),
                         "rms_by_slot": self.pivot("slot"), "rms_by_maneuver": self.pivot("maneuver"),
                         "records": self.records,
                         "provenance": self.provenance or collect_provenance()})

    def write_json(self, path: str | Path) -> None:
        """:meth:`to_dict` as JSON (:func:`agents.common.paths.write_json`)."""
        write_json(path, self.to_dict())

    def plot(self, out_dir: str | Path, slot: str | None = None) -> list[Path]:
        """PNGs for one slot (default the first): error vs time per policy, and trajectories, one of
        each per noise level; returns their paths."""
        from agents.benchmark.plots import plot_errors, plot_trajectories

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        slot = self.slots[0] if slot is None else slot
        files = []
        for noise in self.noise_levels:
            tag = f"noise{noise:g}px".replace(".", "p")
            files.append(plot_errors(self, noise, out / f"error_{tag}.png", slot))
            files.append(plot_trajectories(self, noise, out / f"trajectories_{tag}.png", slot))
        return files


def _column(row: dict[str, Any], by: str) -> str:
    return f"{row['maneuver']} @ {row['slot']}" if by == "scenario" else row[by]


def _ci(row: dict[str, Any]) -> str:
    lo, hi = row["rms_lo"], row["rms_hi"]
    return "-" if not (math.isfinite(lo) and math.isfinite(hi)) else f"{lo:.3f} - {hi:.3f}"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isinf(v):
            return "inf"
        if math.isnan(v):
            return "-"
        return f"{v:.3f}" if abs(v) < 100 else f"{v:.1f}"
    return str(v)


#: column headers of the human tables for record keys (the keys stay as they are in CSV and JSON)
HEADERS = {"noise_std": "noise (px)"}


def _md_table(rows: list[dict[str, Any]], cols: list[str],
              headers: dict[str, str] | None = None) -> list[str]:
    headers = {**HEADERS, **(headers or {})}
    text_cols = ("policy", "maneuver", "slot", "ci", "best_baseline", "worse_in")
    out = ["| " + " | ".join(headers.get(c, c) for c in cols) + " |",
           "|" + "|".join("---" if c in text_cols else "---:" for c in cols) + "|"]
    for r in rows:
        out.append("| " + " | ".join(f"{r[c]:g}" if c == "noise_std" else _fmt(r.get(c, ""))
                                     for c in cols) + " |")
    return out
