"""What ``vfl bench`` reports: the machine, ratios against the peers, the markdown table, the plot.

``vfl bench`` writes its files with :mod:`agents.common.paths` (atomically).
"""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from agents.common.paths import save_figure
from agents.common.text import plural

__all__ = ["machine", "spread", "ratios", "variation", "against", "machine_differences", "warnings_of",
           "main_job_lines",
           "thread_lines", "markdown", "plot"]

VERSIONS = ("numpy", "numba", "gymnasium", "pettingzoo", "stable_baselines3", "torch", "mpe2", "vmas")


def machine() -> dict[str, Any]:
    """CPU model (``/proc/cpuinfo``), core count, load, Python and package versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for name in VERSIONS:
        try:
            versions[name] = metadata.version(name.replace("_", "-"))
        except metadata.PackageNotFoundError:
            versions[name] = None
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {"cpu": cpu, "cores": os.cpu_count(), "load_1min_at_start": load,
            "python": platform.python_version(), "platform": platform.platform(), "versions": versions,
            "jit": os.environ.get("VFL_ENV_JIT", "default")}


def _rates(runs: list[dict[str, float]]) -> list[float]:
    return [r["agent_steps"] / r["seconds"] for r in runs]


def spread(values: list[float]) -> float | None:
    """``(max - min) / median`` of one case's repeats (0.1: the repeats span 10 % of the median);
    None for fewer than two repeats.

    >>> spread([90.0, 100.0, 110.0])
    0.2
    """
    import statistics

    if len(values) < 2:
        return None
    return (max(values) - min(values)) / statistics.median(values)


def ratios(rows: list[dict[str, Any]], ppo: list[dict[str, Any]] = ()) -> list[dict[str, Any]]:
    """Each peer next to its row of ours: ``ratio = ours / peer`` in agent-steps (frames) per second,
    the ratio of the medians; ``ratio_runs``: ours / peer in each repeat (they are timed back to back),
    so ``min(ratio_runs)`` .. ``max(ratio_runs)`` is how much the ratio moved from repeat to repeat."""
    by_key = {r["key"]: r for r in rows}
    out = []
    for peer in rows:
        ours = by_key.get(peer["peer_of"]) if peer["peer_of"] else None
        if ours is not None:
            runs = [a / b for a, b in zip(_rates(ours.get("runs", [])), _rates(peer.get("runs", [])))]
            out.append({"ours": ours["key"], "peer": peer["key"], "ours_per_s": ours["agent_steps_per_s"],
                        "peer_per_s": peer["agent_steps_per_s"],
                        "ratio": ours["agent_steps_per_s"] / peer["agent_steps_per_s"], "ratio_runs": runs})
    ppo_by_key = {p["key"]: p for p in ppo}
    for peer in ppo:
        ours = ppo_by_key.get(peer["peer_of"]) if peer["peer_of"] else None
        if ours is not None:
            runs = [a / b for a, b in zip(ours.get("frames_per_s_runs", []),
                                          peer.get("frames_per_s_runs", []))]
            out.append({"ours": ours["key"], "peer": peer["key"], "ours_per_s": ours["frames_per_s"],
                        "peer_per_s": peer["frames_per_s"],
                        "ratio": ours["frames_per_s"] / peer["frames_per_s"], "ratio_runs": runs})
    return out


def warnings_of(rows: list[dict[str, Any]], threshold: float) -> list[str]:
    """One line per case whose shortest timed run was under ``threshold`` seconds."""
    return [f"{r['key']}: shortest timed run {min(x['seconds'] for x in r['runs']):.3f} s is under "
            f"{threshold} s; its rate is not to be trusted (raise --seconds)"
            for r in rows if r["too_short"]]


def _rate(x: float) -> str:
    return f"{x:,.0f}"


def _pct(x: float | None) -> str:
    return "" if x is None else f"{100 * x:.0f} %"


def _range(runs: list[float]) -> str:
    return f"{min(runs):.2f}-{max(runs):.2f}x" if len(runs) >= 2 else ""


def variation(data: dict[str, Any]) -> dict[str, Any]:
    """How much the repeats of this run moved: each case's ``spread`` (max - min over median of its
    rates, PPO included), their median and largest (with its case), and the largest relative range
    of an ours / peer ratio over the repeats."""
    import statistics

    cases = {r["key"]: spread(_rates(r["runs"])) for r in data["rows"]}
    cases.update({p["key"]: spread(p["frames_per_s_runs"]) for p in data.get("ppo", [])})
    scaling, job = data.get("thread_scaling"), data.get("main_job")
    if scaling:
        cases.update({f"formation_vector/{scaling['batch']}x{scaling['agents']}/threads={r['threads']}":
                      spread(_rates(r["runs"])) for r in scaling["rows"]})
    if job:
        cases.update({f"evaluate/workers={r['workers']}": spread(r["seconds_runs"]) for r in job["runs"]})
    cases = {k: v for k, v in cases.items() if v is not None}
    ratio = [spread(r["ratio_runs"]) for r in data["ratios"] if len(r.get("ratio_runs", [])) >= 2]
    if not cases:
        return {"spread_median": None, "spread_max": None, "spread_max_case": None, "ratio_spread_max": None}
    worst = max(cases, key=cases.get)
    return {"spread_median": statistics.median(cases.values()), "spread_max": cases[worst],
            "spread_max_case": worst, "ratio_spread_max": max(ratio) if ratio else None}


def _variation_line(data: dict[str, Any]) -> str:
    v, s, m = variation(data), data["settings"], data["machine"]
    if v["spread_max"] is None:
        return ""
    end = m.get("load_1min_at_end")
    load = (f" The 1-min load was {m['load_1min_at_start']:.2f} at the start and {end:.2f} at the end."
            if end is not None and m.get("load_1min_at_start") is not None else "")
    ratio = ("" if v["ratio_spread_max"] is None else
             f"; an ours / peer ratio moved by up to {_pct(v['ratio_spread_max'])} of itself")
    return (f"Run-to-run variation: over the {plural(s['repeats'], 'repeat')} of this run, a case's rate "
            f"spread (max - min over median, the spread columns) by {_pct(v['spread_median'])} in the median "
            f"case and by {_pct(v['spread_max'])} at most ({v['spread_max_case']}){ratio} (the ranges "
            f"in the last column).{load} Another run, at another load, can differ from this one by more "
            "than these spreads.")


def against(data: dict[str, Any], earlier: dict[str, Any], label: str) -> dict[str, Any] | None:
    """The peers' rates in ``data`` against the same peers in an ``earlier`` run (``label`` names it):
    their code is not ours, so what differs is the machine and its load; None if none is in both."""
    import statistics

    def peers(d):
        rates = {r["key"]: r["agent_steps_per_s"] for r in d["rows"] if r["peer_of"]}
        rates.update({p["key"]: p["frames_per_s"] for p in d.get("ppo", []) if p["peer_of"]})
        return rates

    now, then = peers(data), peers(earlier)
    both = [k for k in now if k in then]
    if not both:
        return None
    change = {k: now[k] / then[k] - 1 for k in both}
    worst = max(both, key=lambda k: abs(change[k]))
    return {"run": label, "load_1min_at_start": earlier["machine"].get("load_1min_at_start"),
            "peers": len(both), "change": change,
            "median_abs_change": statistics.median(abs(v) for v in change.values()),
            "max_abs_change": abs(change[worst]), "max_change_case": worst,
            "differences": machine_differences(data["machine"], earlier["machine"])}


def machine_differences(here: dict[str, Any], there: dict[str, Any]) -> list[str]:
    """What differs between two runs' ``machine`` blocks (CPU, cores, Python, platform, JIT, package
    versions), as ``"name A (here) vs B (there)"``: a comparison across runs says so, never silently."""
    out = []
    for key in ("cpu", "cores", "python", "platform", "jit"):
        if here.get(key) != there.get(key):
            out.append(f"{key} {here.get(key)} (here) vs {there.get(key)} (there)")
    a, b = here.get("versions") or {}, there.get("versions") or {}
    for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
            out.append(f"{name} {a.get(name) or 'absent'} (here) vs {b.get(name) or 'absent'} (there)")
    return out


def _against_line(c: dict[str, Any] | None) -> str:
    if c is None:
        return ""
    load = c["load_1min_at_start"]
    load = f", 1-min load {load:.2f} at its start" if load is not None else ""
    return (f"Between runs: the {plural(c['peers'], 'peer')} timed both here and in {c['run']}{load} "
            f"(the same code, so only the machine differs) changed by {_pct(c['median_abs_change'])} in the "
            f"median and by "
            f"{_pct(c['max_abs_change'])} at most ({c['max_change_case']})."
            + (" The two runs differ in more than the load: " + "; ".join(c["differences"]) + "."
               if c.get("differences") else ""))


_PRESETS = {"default": "`vfl evaluate` with its defaults",
            "one-seed": "`vfl evaluate --seeds 1 --noise 0` (one seed, noise-free)"}


def main_job_lines(job: dict[str, Any] | None) -> list[str]:
    """The main job's table (one row per worker count) and what it ran, or nothing."""
    if not job:
        return []
    what = _PRESETS.get(job["preset"], f"`agents.benchmark.harness.run(**{job['options']!r})`")
    base = next(r for r in job["runs"] if r["workers"] == 1)
    lines = ["", "| main job | workers | rows | wall s | spread | rows/s | agent-steps/s | vs 1 worker "
             "| range over repeats |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in job["runs"]:
        vs = base["seconds"] / r["seconds"]
        rng = _range(job["speedup_runs"]) if r is not base else ""
        lines.append(f"| {job['preset']} | {r['workers']} | {job['rows']} | {r['seconds']:.3g} | "
                     f"{_pct(spread(r['seconds_runs']))} | {r['rows_per_s']:,.1f} | "
                     f"{_rate(r['agent_steps_per_s'])} | {vs:.2f}x | {rng} |")
    lines += ["", f"Main job: {what}, {job['rows']} rows (episode records) and {job['agent_steps']:,} "
              "agent-steps per run, timed in this process through `agents.benchmark.harness.run` with "
              f"`workers=1` and with every core ({job['cores']}), the two interleaved; medians of "
              f"{plural(job['repeats'], 'repeat')}, after a warm-up of {job['warmup_s']:.1f} s (imports, JIT "
              "caches, model files: the start-up a fresh `vfl evaluate` adds)."]
    return lines


def thread_lines(scaling: dict[str, Any] | None) -> list[str]:
    """The formation kernel's thread-scaling table, or nothing."""
    if not scaling:
        return []
    size = f"{scaling['batch']}x{scaling['agents']}"
    lines = ["", f"| formation kernel B x N | VFL_ENV_THREADS | agent-steps/s | spread | "
             f"vs {plural(scaling['base_threads'], 'thread')} | range over repeats |",
             "|---|---:|---:|---:|---:|---:|"]
    for r in scaling["rows"]:
        flag = " *" if r["too_short"] else ""
        used = "" if r["threads_used"] == [r["threads"]] else f" (ran on {r['threads_used']})"
        rng = _range(r["ratio_runs"]) if r["threads"] != scaling["base_threads"] else ""
        lines.append(f"| {size}{flag} | {r['threads']}{used} | {_rate(r['agent_steps_per_s'])} | "
                     f"{_pct(spread(_rates(r['runs'])))} | {r['ratio']:.2f}x | {rng} |")
    lines += ["", f"Thread scaling: `FormationVectorEnv` {size} (the formation row's env) with each "
              "`VFL_ENV_THREADS` in a fresh subprocess (the variable is read at import), the counts "
              f"interleaved; medians of {plural(scaling['repeats'], 'repeat')}. On a machine whose cores "
              "are busy with other work, more threads can be slower than one (they wait for each other)."]
    return lines


def markdown(data: dict[str, Any]) -> str:
    """The results as a markdown table (ratios against each peer, with each rate's spread over the
    repeats and each ratio's range), the PPO table, the machine and the run-to-run variation."""
    m = data["machine"]
    ratio_of = {r["ours"]: r for r in data["ratios"]}
    lines = ["| env kind | B | N | agent-steps/s | spread | us / agent-step | peer | peer agent-steps/s "
             "| peer spread | ours / peer | range over repeats |",
             "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|"]
    for r in data["rows"]:
        if r["peer_of"]:
            continue
        flag = " *" if r["too_short"] else ""
        cells = [r["kind"] + flag, str(r["batch"]), str(r["agents"]), _rate(r["agent_steps_per_s"]),
                 _pct(spread(_rates(r["runs"]))), f"{r['us_per_agent_step']:.3g}"]
        peer = ratio_of.get(r["key"])
        if peer is not None:
            p = next(x for x in data["rows"] if x["key"] == peer["peer"])
            cells += [p["kind"] + (" *" if p["too_short"] else ""), _rate(peer["peer_per_s"]),
                      _pct(spread(_rates(p["runs"]))), f"{peer['ratio']:.2f}x",
                      _range(peer.get("ratio_runs", []))]
        else:
            cells += ["", "", "", "", ""]
        lines.append("| " + " | ".join(cells) + " |")
    if data.get("ppo"):
        lines += ["", "| SB3 PPO training | SB3 slots | frames/s | spread | vs Pendulum-v1 "
                  "| range over repeats |",
                  "|---|---:|---:|---:|---:|---:|"]
        pend = next((p for p in data["ppo"] if p["key"] == "ppo/Pendulum-v1"), None)
        for p in data["ppo"]:
            vs, rng = "", ""
            if pend:
                vs = f"{p['frames_per_s'] / pend['frames_per_s']:.2f}x"
                rng = _range([a / b for a, b in zip(p["frames_per_s_runs"], pend["frames_per_s_runs"])])
            name = p["key"].removeprefix("ppo/")
            lines.append(f"| {name} | {p['slots']} | {_rate(p['frames_per_s'])} | "
                         f"{_pct(spread(p['frames_per_s_runs']))} | {vs} | {rng if p is not pend else ''} |")
    lines += thread_lines(data.get("thread_scaling")) + main_job_lines(data.get("main_job"))
    v = m["versions"]
    s = data["settings"]
    load = m["load_1min_at_start"]
    lines += ["", f"Machine: {m['cpu']}, {m['cores']} cores (1-min load {load:.2f} at start); "
              f"Python {m['python']}, numpy {v['numpy']}, numba {v['numba']}, gymnasium {v['gymnasium']}, "
              f"pettingzoo {v['pettingzoo']}, torch {v['torch']}, SB3 {v['stable_baselines3']}, "
              f"mpe2 {v['mpe2']}, vmas {v['vmas']}.  Medians of {plural(s['repeats'], 'interleaved repeat')} "
              f"of about {s['seconds']} s each."]
    spread_line = " ".join(t for t in (_variation_line(data), _against_line(data.get("against"))) if t)
    if spread_line:
        lines += ["", spread_line]
    if data["missing_peers"]:
        lines.append(f"Missing peers (not installed, not timed): {', '.join(data['missing_peers'])}.")
    short = [r["key"] for r in data["rows"] if r["too_short"]]
    if short:
        lines.append(f"Warning (*): timed runs under {s['min_trusted_s']} s, not to be trusted: "
                     f"{', '.join(short)}.")
    return "\n".join(lines) + "\n"


def plot(data: dict[str, Any], path: str | Path) -> Path:
    """PNG: cost per agent-step (us) against B * N, log-log, one line per series, peers as points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.6), dpi=110)
    series: dict[str, list[dict]] = {}
    for r in data["rows"]:
        if r["series"]:
            series.setdefault(r["series"], []).append(r)
    for name, rows in series.items():
        rows = sorted(rows, key=lambda r: r["batch_x_agents"])
        ax.plot([r["batch_x_agents"] for r in rows], [r["us_per_agent_step"] for r in rows], "o-",
                label=f"ours: {name}")
    for r in data["rows"]:
        if not r["series"]:
            label = f"peer: {r['kind']} (vs {r['peer_of']})" if r["peer_of"] else f"ours: {r['kind']}"
            ax.plot([r["batch_x_agents"]], [r["us_per_agent_step"]], "s" if r["peer_of"] else "^",
                    ms=8 if r["peer_of"] else 7, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("agents stepped per call (B x N)")
    ax.set_ylabel("cost per agent-step (\u00b5s, log)")
    s = data["settings"]
    ax.set_title(f"vfl bench on {data['machine']['cpu']}\nour envs with {s.get('noise_std', 1.0):g} px noise "
                 f"and {100 * s.get('dropout', 0.05):g} % dropout; "
                 f"medians of {plural(s['repeats'], 'repeat')}",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7.5, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False,
              title="triangles, lines: ours; squares: peers", title_fontsize=7.5)
    fig.tight_layout()
    try:
        return save_figure(fig, path, format="png")
    finally:
        plt.close(fig)

