"""Robustness sweeps: the benchmark at each level of one env config keyword (``vfl evaluate --sweep``).

A sweep ``NAME=V1,V2,...`` runs :func:`agents.benchmark.harness.run` once per level, with ``NAME``
set to that level in every scenario's env and every other keyword at its default (one sweep at a
time).  Every level meets the same seeds, hence the same leaders, starts and noise keys (the sim
draws them from the seed alone, counter-based): common random numbers across levels and policies,
so a difference between two levels is the keyword's and nothing else's.

Level syntax (:func:`parse_sweep`): levels are separated by ``,``; a level is a number (``2``,
``0.05``, ``1e-3``), or for a keyword that takes a tuple (``actuator_tau``, ``accel_max``,
``slip_std``: ``(v, w)``; ``start_spread``: three numbers) its components joined by ``:``
(``actuator_tau=0:0,0.1:0.05``).  A single number for a ``(v, w)`` keyword is passed to the env as it
is, which applies it to both channels (``actuator_tau=0,0.1,0.3``).  Sweepable
(:func:`sweepable_keywords`): every env config keyword whose default is a number or a tuple of
numbers, except those of the scenario grid (``noise_std``: ``--noise``; ``desired``: ``--slots``;
``n_followers``: ``--n-followers``).  Each level is checked by building its env config
(:func:`vfl_env.make_config`, with every slot of the run) before any episode: a bad level gets the
env's own message.

Results (:class:`SweepResult`): records (the benchmark's, each with ``sweep`` and ``level``), and per
sweep a table (policy x level: mean RMS image error over every scenario with its 95 % t-interval over
seeds, episodes lost of the total; :meth:`SweepResult.markdown`), a plot (mean RMS with the CI band
against the level, one line per policy, lost episodes marked, one panel per noise level;
:meth:`SweepResult.plot`) and where each policy breaks (:meth:`SweepResult.breaking_points`: the first
level at which its mean RMS is twice its first level's, the first with an episode lost, and the
levels at which it has the lowest mean RMS).

A level equal to the env default (``latency_steps=0``, ``actuator_tau=0``, ...) is the nominal
benchmark; it is run once and shared by every sweep (``share_nominal``; the same records as running
it again, by common random numbers).

>>> s = parse_sweep("start_spread=0.4:0.4:0.3,0.2:0.2:0.1")
>>> s.name, s.levels, s.labels
('start_spread', ((0.4, 0.4, 0.3), (0.2, 0.2, 0.1)), ('0.4:0.4:0.3', '0.2:0.2:0.1'))
>>> parse_sweep("dt=0.05,0.1").levels
(0.05, 0.1)

(Over ~400 lines: one result: the levels' checks, the runs with common random numbers, and the
table, figure, breaking points and sentences drawn from them.)
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark.results import Benchmark, jsonable
from agents.common.paths import write_text
from agents.common.provenance import collect as collect_provenance
from agents.common.text import plural

__all__ = ["Sweep", "SweepResult", "GRID_KEYWORDS", "sweepable_keywords", "parse_sweep", "parse_sweeps",
           "check_sweeps", "run_sweeps", "LEVEL_SYNTAX"]

#: config keywords that are axes of the benchmark's own scenario grid, with the flag that sets them
GRID_KEYWORDS = {"noise_std": "--noise", "desired": "--slots", "n_followers": "--n-followers",
                 "maneuver": "--maneuvers"}
#: how a level is written (for messages and --help)
LEVEL_SYNTAX = ("NAME=V1,V2,... (levels separated by ','; a tuple keyword's level: one number for every "
                "component, or the components joined by ':', e.g. actuator_tau=0,0.1:0.05)")


def _is_number(value: Any) -> bool:
    return (isinstance(value, (int, float, np.integer, np.floating))
            and not isinstance(value, (bool, np.bool_)))


def sweepable_keywords() -> tuple[str, ...]:
    """The env config keywords a sweep may vary: every keyword of :class:`vfl_env.sim.config.WorldConfig`
    whose default is a number or a tuple of numbers, except :data:`GRID_KEYWORDS`."""
    from vfl_env.sim.config import WorldConfig

    out = []
    for f in dataclasses.fields(WorldConfig):
        if not f.init or f.name in GRID_KEYWORDS:
            continue
        d = f.default
        if _is_number(d) or (isinstance(d, tuple) and d and all(_is_number(x) for x in d)):
            out.append(f.name)
    return tuple(out)


@dataclass(frozen=True)
class Sweep:
    """One sweep: the keyword ``name`` and its ``levels`` (env values: a number or a tuple of numbers),
    with ``labels`` (the levels as written, for tables and plots)."""

    name: str
    levels: tuple[Any, ...]
    labels: tuple[str, ...]

    @property
    def text(self) -> str:
        """The sweep as written on the command line."""
        return f"{self.name}={','.join(self.labels)}"

    @property
    def numeric(self) -> bool:
        """Whether every level is one number (then a plot's x axis is the level itself)."""
        return all(_is_number(v) for v in self.levels)


def _number(text: str) -> int | float:
    try:
        return int(text)
    except ValueError:
        return float(text)  # ValueError for anything that is not a number


def parse_sweep(text: str, flag: str = "--sweep") -> Sweep:
    """A :class:`Sweep` from ``NAME=V1,V2,...``; ``ValueError`` naming ``flag``, the text and what is
    allowed.  The values are checked against the env only by :func:`check_sweeps`."""
    if not isinstance(text, str):
        raise ValueError(f"{flag} takes {LEVEL_SYNTAX}, got {text!r}")
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ValueError(f"{flag} takes {LEVEL_SYNTAX}, got {text!r}")
    known = sweepable_keywords()
    if name not in known:
        from vfl_env.sim.config import CONFIG_KEYWORDS

        if name in GRID_KEYWORDS:
            why = f"{name!r} is an axis of the scenario grid (set it with {GRID_KEYWORDS[name]})"
        elif name in CONFIG_KEYWORDS:
            why = f"{name!r} is not a numeric env keyword"
        else:
            why = f"{name!r} is not an env config keyword"
        raise ValueError(f"{flag} {text!r}: {why}; sweepable keywords: {', '.join(known)}")
    items = [v.strip() for v in values.split(",")]
    if items == [""]:
        raise ValueError(f"{flag} {text!r}: no levels; give at least one, as {LEVEL_SYNTAX}")
    levels = []
    for item in items:
        try:
            parts = [_number(p.strip()) for p in item.split(":")]
        except ValueError:
            raise ValueError(f"{flag} {text!r}: level {item!r} is not a number (a level is a number, or "
                             "for a tuple keyword its components joined by ':', e.g. 0.1:0.05)") from None
        levels.append(parts[0] if len(parts) == 1 else tuple(parts))
    return Sweep(name, tuple(levels), tuple(items))


def parse_sweeps(items: Sequence[str] | None, flag: str = "--sweep") -> list[Sweep]:
    """:func:`parse_sweep` of each item; a keyword swept twice is an error."""
    sweeps = [parse_sweep(item, flag) for item in items or ()]
    seen: dict[str, str] = {}
    for s in sweeps:
        if s.name in seen:
            raise ValueError(f"{flag} sweeps {s.name!r} twice ({seen[s.name]!r} and {s.text!r}); give each "
                             "keyword once, with all its levels")
        seen[s.name] = s.text
    return sweeps


def check_sweeps(sweeps: Sequence[Sweep], config: dict[str, Any] | None = None,
                 slots: Sequence[Any] = ((1.5, 1.0),), flag: str = "--sweep") -> None:
    """Build the env config of every level of every sweep (with ``config``, the run's other env
    keywords, and each of ``slots``) before any work: ``ValueError`` with the env's own message for a
    bad level, for a level given twice (as the env reads it: ``0`` and ``0:0`` of a ``(v, w)``
    keyword are one level) and for a keyword the run already sets."""
    from agents.benchmark.harness import scenario_slots
    from vfl_env import make_config

    config = dict(config or {})
    for s in sweeps:
        if s.name in config:
            raise ValueError(f"{flag} {s.text!r}: {s.name} is also set to {config[s.name]!r} for the whole "
                             "run; give it either as a sweep or as a setting")
        seen: dict[Any, str] = {}
        for value, label in zip(s.levels, s.labels):
            for slot in slots:
                try:
                    level = {**config, s.name: value}  # a wedge's V scaled to the slot, as the run's
                    cfg = make_config(**{**level, "desired": scenario_slots(level, tuple(slot))})
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"{flag} {s.text!r}: level {label!r}: {exc}") from None
            key = jsonable(getattr(cfg, s.name))
            key = tuple(key) if isinstance(key, list) else key
            if key in seen:
                raise ValueError(f"{flag} {s.text!r}: levels {seen[key]!r} and {label!r} are the same value "
                                 f"({key!r}); give each level once")
            seen[key] = label


def _is_default(name: str, value: Any, config: dict[str, Any]) -> bool:
    """Whether ``name=value`` leaves the env config ``config`` as it is (as the env reads both)."""
    from vfl_env import make_config

    return jsonable(getattr(make_config(**{**config, name: value}), name)) == jsonable(
        getattr(make_config(**config), name))


def run_sweeps(policies: Any, maneuvers: Sequence[Any], seeds: Sequence[int], noise_levels: Sequence[float],
               sweeps: Sequence[Sweep | str], *, share_nominal: bool = True, progress: bool = True,
               **kwargs: Any) -> SweepResult:
    """The benchmark (:func:`agents.benchmark.harness.run` with ``policies``, ``maneuvers``, ``seeds``,
    ``noise_levels`` and ``kwargs``: ``slots``, ``n_followers``, env config, ...) at each level of each
    sweep (strings are parsed by :func:`parse_sweep`); every level is checked first
    (:func:`check_sweeps`).  ``share_nominal``: a level equal to the env default is run once for all
    sweeps.  Returns a :class:`SweepResult`."""
    from agents.benchmark.harness import DEFAULT_SLOTS, run, scenario_slots

    sweeps = [parse_sweep(s) if isinstance(s, str) else s for s in sweeps]
    if not sweeps:
        raise ValueError("sweeps must not be empty")
    names = [s.name for s in sweeps]
    if len(set(names)) != len(names):
        parse_sweeps([s.text for s in sweeps])  # raises, naming the keyword given twice
    harness_keys = {"slots", "n_followers", "formation", "start", "late", "settle_threshold", "workers"}
    config = {k: v for k, v in kwargs.items() if k not in harness_keys}
    slots = kwargs.get("slots") or ([config["desired"]] if "desired" in config else DEFAULT_SLOTS)
    n = kwargs.get("n_followers", 1)
    group = {"n_followers": n, "formation": kwargs.get("formation", "chain")} if n > 1 else {}
    base = {k: v for k, v in {**config, **group}.items() if k != "desired"}
    check_sweeps(sweeps, base, slots)
    base["desired"] = scenario_slots(base, tuple(slots[0]))
    result = SweepResult(sweeps=list(sweeps))
    nominal: Benchmark | None = None
    total = sum(len(s.levels) for s in sweeps)
    done = 0
    for s in sweeps:
        benches = []
        for value, label in zip(s.levels, s.labels):
            done += 1
            shared = share_nominal and _is_default(s.name, value, base)
            if progress:
                note = " (the nominal run, shared)" if shared and nominal is not None else ""
                print(f"sweep {s.name}={label} ({done}/{total}){note}", file=sys.stderr)
            if shared and nominal is not None:
                bench = nominal
            else:
                bench = run(policies, maneuvers, seeds, noise_levels, progress=progress,
                            **kwargs, **({} if shared else {s.name: value}))
                if shared:
                    nominal = bench
            benches.append(bench)
        result.benches[s.name] = benches
    first = result.benches[sweeps[0].name][0]
    result.settings = {**first.settings, "config": jsonable(config), "n_followers": first.n_followers,
                       "formation": first.formation, "sweeps": {s.name: list(s.labels) for s in sweeps}}
    return result


def _fmt(v: float) -> str:
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3g}"


@dataclass
class SweepResult:
    """Results of :func:`run_sweeps`: per sweep name, one :class:`agents.benchmark.results.Benchmark`
    per level (``benches``), in the order of ``sweeps``."""

    sweeps: list[Sweep]
    benches: dict[str, list[Benchmark]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    #: what produced it (see :attr:`agents.benchmark.results.Benchmark.provenance`)
    provenance: dict[str, Any] = field(default_factory=dict)
    #: policy label -> the run set it belongs to (``vfl evaluate``'s ``NAME=sb3:GLOB``); a policy not
    #: in it is a group of its own (the figures give each group one colour)
    groups: dict[str, str] = field(default_factory=dict)

    def sweep(self, name: str) -> Sweep:
        for s in self.sweeps:
            if s.name == name:
                return s
        raise ValueError(f"no sweep {name!r}; swept: {[s.name for s in self.sweeps]}")

    @property
    def records(self) -> list[dict[str, Any]]:
        """Every benchmark record, with ``sweep`` (the keyword) and ``level`` (its value) first."""
        out = []
        for s in self.sweeps:
            for value, bench in zip(s.levels, self.benches[s.name]):
                out += [{"sweep": s.name, "level": value, **r} for r in bench.records]
        return out

    def table(self, name: str) -> list[dict[str, Any]]:
        """One row per (noise, policy, level) of sweep ``name``: ``rms`` with ``rms_lo``/``rms_hi`` (95 %
        t-interval over seeds of the per-seed means over every scenario, clipped at 0), ``lost`` and
        ``episodes`` (:meth:`agents.benchmark.results.Benchmark.ranking` at that level)."""
        s = self.sweep(name)
        rows = []
        for value, label, bench in zip(s.levels, s.labels, self.benches[name]):
            for r in bench.ranking():
                rows.append({"sweep": name, "level": value, "label": label, "policy": r["policy"],
                             "noise_std": r["noise_std"], "rms": r["rms"], "rms_lo": r["rms_lo"],
                             "rms_hi": r["rms_hi"], "lost": r["lost"], "episodes": r["episodes"]})
        return rows

    def _grid(self, name: str) -> tuple[list[str], list[float], dict[tuple, dict[str, Any]]]:
        rows = self.table(name)
        first = self.benches[name][0]
        policies, noises = first.policies, first.noise_levels  # as given, not ranked
        return policies, noises, {(r["policy"], r["noise_std"], r["label"]): r for r in rows}

    def markdown(self, name: str | None = None, heading: str = "###") -> str:
        """The table of sweep ``name`` (None: every sweep, each under a ``heading``): a row per (policy,
        noise level), a column per level, cells ``mean RMS [95 % CI] lost/episodes``."""
        if name is None:
            return "\n".join(f"{heading} {s.name}\n\n" + self.markdown(s.name) for s in self.sweeps)
        s = self.sweep(name)
        policies, noises, cell = self._grid(name)
        bench = self.benches[name][0]
        n_scen = len(bench.slots) * len(bench.maneuvers)
        lines = [f"Mean RMS image error |p - p*| over {plural(n_scen, 'scenario')} "
                 f"({plural(len(bench.maneuvers), 'maneuver')} x {plural(len(bench.slots), 'slot')}), "
                 f"{plural(len(bench.seeds), 'seed')}, at each level of `{name}` (every other keyword at "
                 "its default; the same seeds, leaders and noise at every level); [95 % CI: t-interval "
                 "over seeds]; lost/episodes: episodes that ended early, of the total:", "",
                 "| policy | noise (px) | " + " | ".join(f"{name} = {lab}" for lab in s.labels) + " |",
                 "|---|---:|" + "---:|" * len(s.labels)]
        for noise in noises:
            for pol in policies:
                cells = []
                for lab in s.labels:
                    r = cell.get((pol, noise, lab))
                    if r is None:
                        cells.append("")
                        continue
                    ci = (f" [{_fmt(r['rms_lo'])}, {_fmt(r['rms_hi'])}]"
                          if math.isfinite(r["rms_lo"]) and math.isfinite(r["rms_hi"]) else "")
                    lost = f"**{r['lost']}/{r['episodes']}**" if r["lost"] else f"0/{r['episodes']}"
                    cells.append(f"{_fmt(r['rms'])}{ci} {lost}")
                lines.append(f"| {pol} | {noise:g} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def breaking_points(self) -> list[dict[str, Any]]:
        """Per sweep, noise level and policy: ``first_rms`` (mean RMS at the first level), ``doubles_at``
        (the first level at which the mean RMS is at least twice that, None if none), ``lost_from``
        (the first level with an episode lost, None if none) and ``best_at`` (the levels at which it
        is the best policy: the fewest episodes lost, then the lowest mean RMS; every one of a tie)."""
        out = []
        for s in self.sweeps:
            policies, noises, cell = self._grid(s.name)
            for noise in noises:
                best = {}
                for lab in s.labels:  # fewest episodes lost first, then the lowest mean RMS
                    keys = {p: (cell[(p, noise, lab)]["lost"], cell[(p, noise, lab)]["rms"]) for p in policies
                            if (p, noise, lab) in cell and not math.isnan(cell[(p, noise, lab)]["rms"])}
                    best[lab] = {p for p, k in keys.items() if k == min(keys.values())}  # ties: all
                for pol in policies:
                    rows = [cell.get((pol, noise, lab)) for lab in s.labels]
                    first = rows[0]["rms"] if rows[0] else math.nan
                    doubles = next((lab for lab, r in zip(s.labels, rows)
                                    if r and math.isfinite(first) and r["rms"] >= 2 * first), None)
                    lost = next((lab for lab, r in zip(s.labels, rows) if r and r["lost"]), None)
                    out.append({"sweep": s.name, "noise_std": noise, "policy": pol,
                                "first_level": s.labels[0], "first_rms": first, "doubles_at": doubles,
                                "lost_from": lost,
                                "best_at": [lab for lab in s.labels if pol in best[lab]]})
        return out

    def breaking_markdown(self) -> str:
        """:meth:`breaking_points` as a markdown table."""
        lines = ["Where each policy breaks: the first level at which its mean RMS is at least twice its "
                 "first level's, the first level with an episode lost, and the levels at which it is "
                 "the best policy (the fewest episodes lost, then the lowest mean RMS; - : none):", "",
                 "| sweep | noise (px) | policy | RMS at first level | RMS x2 at | episodes lost from "
                 "| best at |",
                 "|---|---:|---|---:|---:|---:|---|"]
        for r in self.breaking_points():
            lines.append(f"| {r['sweep']} | {r['noise_std']:g} | {r['policy']} | {_fmt(r['first_rms'])} "
                         f"(at {r['first_level']}) | {r['doubles_at'] or '-'} | {r['lost_from'] or '-'} | "
                         f"{', '.join(r['best_at']) or '-'} |")
        return "\n".join(lines) + "\n"

    def summary_sentences(self) -> str:
        """One generated line per policy: where it wins (the levels at which it is the best policy,
        :meth:`breaking_points`), where its error doubles and where it loses episodes, per noise level
        (noise levels with the same finding share one clause)."""
        points = self.breaking_points()
        policies = list(dict.fromkeys(r["policy"] for r in points))
        noises = list(dict.fromkeys(r["noise_std"] for r in points))
        lines = []
        for pol in policies:
            clauses: dict[str, list[float]] = {}
            for noise in noises:
                mine = [r for r in points if r["policy"] == pol and r["noise_std"] == noise]
                n_levels = {s.name: len(s.levels) for s in self.sweeps}
                wins = [f"{r['sweep']} " + ("(every level)" if len(r["best_at"]) == n_levels[r["sweep"]]
                                            else ", ".join(r["best_at"])) for r in mine if r["best_at"]]
                doubles = [f"{r['sweep']} {r['doubles_at']}" for r in mine if r["doubles_at"]]
                lost = [f"{r['sweep']} {r['lost_from']}" for r in mine if r["lost_from"]]
                text = (f"best at {' and '.join(wins) if wins else 'no level'}; "
                        + (f"RMS x2 at {', '.join(doubles)}" if doubles else "RMS never doubles") + "; "
                        + (f"episodes lost from {', '.join(lost)}" if lost else "no episode lost"))
                clauses.setdefault(text, []).append(noise)
            parts = [f"at {' and '.join(f'{n:g}' for n in ns)} px: {text}." for text, ns in clauses.items()]
            lines.append(f"- **{pol}** " + " At ".join(p if i == 0 else p[3:] for i, p in enumerate(parts)))
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        return jsonable({"settings": self.settings,
                         "sweeps": [{"name": s.name, "levels": list(s.levels), "labels": list(s.labels),
                                     "table": self.table(s.name)} for s in self.sweeps],
                         "breaking_points": self.breaking_points(), "records": self.records,
                         "provenance": self.provenance or collect_provenance()})

    def write_json(self, path: str | Path) -> None:
        write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")

    def write_csv(self, path: str | Path, summary: bool = False) -> None:
        """The records (or with ``summary`` the sweep tables' rows), each with ``sweep`` and ``level``."""
        import csv
        import io

        rows = [r for s in self.sweeps for r in self.table(s.name)] if summary else self.records
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows([{k: (":".join(map(str, v)) if isinstance(v, tuple) else v) for k, v in r.items()}
                          for r in rows])
        write_text(path, buf.getvalue())

    def plot(self, name: str, path: str | Path) -> Path:
        """Save the figure of sweep ``name`` (:func:`sweep_figure`) as a PNG at ``path`` (not
        palette-quantised: the overlapping bands would shift the lines' colours)."""
        import matplotlib.pyplot as plt

        from agents.common.paths import save_figure

        fig = sweep_figure(self, name)
        try:
            return save_figure(fig, Path(path), dpi=100, format="png")
        finally:
            plt.close(fig)

    def write(self, out_dir: str | Path) -> list[Path]:
        """Per sweep ``sweep_<name>.md`` (its table) and ``sweep_<name>.png`` (its plot) in ``out_dir``,
        and ``breaking_points.md``; returns the paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for s in self.sweeps:
            files.append(write_text(out / f"sweep_{s.name}.md", self.markdown(s.name)))
            files.append(self.plot(s.name, out / f"sweep_{s.name}.png"))
        files.append(write_text(out / "breaking_points.md", self.breaking_markdown()))
        return files

    def section(self, readme: str | Path, out_dir: str | Path | None) -> str:
        """The markdown of a README section (``vfl evaluate --sweep ... --readme README``): the generated
        sentences, then per sweep its table and (with ``out_dir``) its figure, linked relative to
        ``readme``'s folder, then the breaking points."""
        lines = ["Where each policy wins and where it breaks (generated from the tables below):", "",
                 self.summary_sentences()]
        for s in self.sweeps:
            lines += [f"### {s.name}", "", self.markdown(s.name)]
            if out_dir is not None:
                rel = os.path.relpath(Path(out_dir).resolve() / f"sweep_{s.name}.png",
                                      Path(readme).resolve().parent)
                lines += [f"![mean RMS against {s.name}]({Path(rel).as_posix()})", ""]
        lines += ["### Breaking points", "", self.breaking_markdown()]
        return "\n".join(lines)


def line_looks(policies: Sequence[str], groups: dict[str, str] | None = None) -> dict[str, tuple]:
    """``{policy: (colour, line style, marker)}``: one colour per group (``groups``: policy -> its run
    set; a policy not in it is a group of its own), none repeated up to 20 groups
    (:func:`agents.benchmark.stats.group_colors`); a set's runs apart by line style and marker."""
    from agents.benchmark.stats import group_colors

    groups = groups or {}
    group = {p: groups.get(p, p) for p in policies}
    color = group_colors(list(dict.fromkeys(group.values())))
    styles, markers = ["-", "--", "-.", ":"], ["o", "s", "^", "D", "v"]
    member = {p: [q for q in policies if group[q] == group[p]].index(p) for p in policies}
    return {p: (color[group[p]], styles[member[p] % len(styles)], markers[member[p] % len(markers)])
            for p in policies}


def sweep_figure(result: SweepResult, name: str):
    """Mean RMS image error (line) with its 95 % CI band against the level of sweep ``name``, one line
    per policy, one panel per noise level; a level with an episode lost is marked by a large hollow
    marker labelled lost/episodes.  The y axis is logarithmic when the values span more than a decade.
    Tuple-valued levels are placed evenly, labelled as written.  The matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.benchmark.plots import legend_columns

    s = result.sweep(name)
    policies, noises, cell = result._grid(name)
    x = [float(v) for v in s.levels] if s.numeric else list(range(len(s.levels)))
    fig, axes = plt.subplots(1, len(noises), figsize=(5.6 * len(noises), 4.4), squeeze=False,
                             layout="constrained")
    look = line_looks(policies, result.groups)
    for ax, noise in zip(axes[0], noises):
        values = [cell[(p, noise, lab)]["rms"] for p in policies for lab in s.labels
                  if (p, noise, lab) in cell]
        positive = [v for v in values if math.isfinite(v) and v > 0]
        log = bool(positive) and max(positive) / min(positive) > 10
        floor = 0.5 * min(positive) if positive else 0.0  # a band's lower end on a log axis
        for j, pol in enumerate(policies):
            rows = [cell.get((pol, noise, lab)) for lab in s.labels]
            mean = np.array([r["rms"] if r else np.nan for r in rows], dtype=float)
            lo = np.array([r["rms_lo"] if r else np.nan for r in rows], dtype=float)
            hi = np.array([r["rms_hi"] if r else np.nan for r in rows], dtype=float)
            mean[~np.isfinite(mean)] = np.nan
            if log:
                lo = np.maximum(lo, floor)
            color, ls, marker = look[pol]
            ax.plot(x, mean, marker=marker, ls=ls, color=color, lw=1.5, ms=4, label=pol)
            ax.fill_between(x, lo, hi, color=color, alpha=0.08, lw=0)
            for xi, r, m in zip(x, rows, mean):
                if r and r["lost"] and np.isfinite(m):
                    ax.plot(xi, m, "o", ms=11, mfc="none", mec=color, mew=1.8)
                    ax.annotate(f"{r['lost']}/{r['episodes']}", (xi, m), textcoords="offset points",
                                xytext=(7, 6 - 9 * (j % 4)), fontsize=7, color=color)
        if log:
            ax.set_yscale("log")
        ax.margins(x=0.08)
        ax.set_xticks(x)
        ax.set_xticklabels(s.labels)
        ax.set_xlabel(name)
        ax.set_ylabel("mean RMS image error |p - p*|" + (" (log)" if log else ""))
        ax.set_title(f"pixel noise {noise:g} px")
        ax.grid(alpha=0.3)
    bench = result.benches[name][0]
    n_scen = len(bench.slots) * len(bench.maneuvers)
    fig.suptitle(f"Robustness to {name}: mean RMS over {plural(n_scen, 'scenario')}, "
                 f"{plural(len(bench.seeds), 'seed')} (band: 95 % CI; ring: episodes lost, lost/episodes)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=legend_columns(fig, labels), frameon=False)
    return fig
