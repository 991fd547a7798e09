"""What ``vfl bench`` reports: the machine, ratios against the peers, the markdown table, the plot.

Every file is written atomically (a temporary file in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import json
import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from agents.paths import save_figure, write_text

__all__ = ["machine", "ratios", "warnings_of", "markdown", "plot", "write_atomic", "write_json"]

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


def ratios(rows: list[dict[str, Any]], ppo: list[dict[str, Any]] = ()) -> list[dict[str, Any]]:
    """Each peer next to its row of ours: ``ratio = ours / peer`` in agent-steps (frames) per second."""
    by_key = {r["key"]: r for r in rows}
    out = []
    for peer in rows:
        ours = by_key.get(peer["peer_of"]) if peer["peer_of"] else None
        if ours is not None:
            out.append({"ours": ours["key"], "peer": peer["key"], "ours_per_s": ours["agent_steps_per_s"],
                        "peer_per_s": peer["agent_steps_per_s"],
                        "ratio": ours["agent_steps_per_s"] / peer["agent_steps_per_s"]})
    ppo_by_key = {p["key"]: p for p in ppo}
    for peer in ppo:
        ours = ppo_by_key.get(peer["peer_of"]) if peer["peer_of"] else None
        if ours is not None:
            out.append({"ours": ours["key"], "peer": peer["key"], "ours_per_s": ours["frames_per_s"],
                        "peer_per_s": peer["frames_per_s"],
                        "ratio": ours["frames_per_s"] / peer["frames_per_s"]})
    return out


def warnings_of(rows: list[dict[str, Any]], threshold: float) -> list[str]:
    """One line per case whose shortest timed run was under ``threshold`` seconds."""
    return [f"{r['key']}: shortest timed run {min(x['seconds'] for x in r['runs']):.3f} s is under "
            f"{threshold} s; its rate is not to be trusted (raise --seconds)"
            for r in rows if r["too_short"]]


def _rate(x: float) -> str:
    return f"{x:,.0f}"


def markdown(data: dict[str, Any]) -> str:
    """The results as a markdown table (ratios against each peer), the PPO table, the machine."""
    m = data["machine"]
    ratio_of = {r["ours"]: r for r in data["ratios"]}
    lines = ["| env kind | B | N | agent-steps/s | us / agent-step | peer | peer agent-steps/s "
             "| ours / peer |", "|---|---:|---:|---:|---:|---|---:|---:|"]
    for r in data["rows"]:
        if r["peer_of"]:
            continue
        flag = " *" if r["too_short"] else ""
        cells = [r["kind"] + flag, str(r["batch"]), str(r["agents"]), _rate(r["agent_steps_per_s"]),
                 f"{r['us_per_agent_step']:.3g}"]
        peer = ratio_of.get(r["key"])
        if peer is not None:
            p = next(x for x in data["rows"] if x["key"] == peer["peer"])
            cells += [p["kind"] + (" *" if p["too_short"] else ""), _rate(peer["peer_per_s"]),
                      f"{peer['ratio']:.2f}x"]
        else:
            cells += ["", "", ""]
        lines.append("| " + " | ".join(cells) + " |")
    if data.get("ppo"):
        lines += ["", "| SB3 PPO training | SB3 slots | frames/s | vs Pendulum-v1 |", "|---|---:|---:|---:|"]
        pend = next((p for p in data["ppo"] if p["key"] == "ppo/Pendulum-v1"), None)
        for p in data["ppo"]:
            vs = f"{p['frames_per_s'] / pend['frames_per_s']:.2f}x" if pend else ""
            name = p["key"].removeprefix("ppo/")
            lines.append(f"| {name} | {p['slots']} | {_rate(p['frames_per_s'])} | {vs} |")
    v = m["versions"]
    s = data["settings"]
    load = m["load_1min_at_start"]
    lines += ["", f"Machine: {m['cpu']}, {m['cores']} cores (1-min load {load:.2f} at start); "
              f"Python {m['python']}, numpy {v['numpy']}, numba {v['numba']}, gymnasium {v['gymnasium']}, "
              f"pettingzoo {v['pettingzoo']}, torch {v['torch']}, SB3 {v['stable_baselines3']}, "
              f"mpe2 {v['mpe2']}, vmas {v['vmas']}.  Medians of {s['repeats']} interleaved repeats of about "
              f"{s['seconds']} s each."]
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

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    series: dict[str, list[dict]] = {}
    for r in data["rows"]:
        if r["series"]:
            series.setdefault(r["series"], []).append(r)
    for name, rows in series.items():
        rows = sorted(rows, key=lambda r: r["batch_x_agents"])
        ax.plot([r["batch_x_agents"] for r in rows], [r["us_per_agent_step"] for r in rows], "o-", label=name)
    for r in data["rows"]:
        if not r["series"]:
            ax.plot([r["batch_x_agents"]], [r["us_per_agent_step"]], "s" if r["peer_of"] else "^",
                    label=r["kind"])
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("agents stepped per call (B x N)")
    ax.set_ylabel("cost per agent-step (us)")
    ax.set_title(f"vfl bench on {data['machine']['cpu']}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    try:
        return save_figure(fig, path, format="png")
    finally:
        plt.close(fig)


def write_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`agents.paths.write_text`)."""
    return write_text(path, text)


def write_json(path: str | Path, data: dict[str, Any]) -> Path:
    return write_atomic(path, json.dumps(data, indent=1) + "\n")
