"""The evaluation harness: policies x maneuvers x noise levels x seeds, with common random numbers.

Every policy meets the same leader trajectory, start and noise sequence: for each (maneuver, noise,
seed) each policy's env is built with the same config (plus the observation keywords that policy
needs, e.g. ``leader_velocity="known"`` for ``fl-full``) and reset with the same seed.  The sim
draws the start and the noise key from that seed alone, and its noise is counter-based, so what
a policy does cannot change what the others see.  Single followers run all seeds at once in a
:class:`vfl_env.FollowTheLeaderVectorEnv` (trajectory-identical to one ``gym.make`` env per seed);
formations (``n_followers > 1``) run ``formation_v0.parallel_env`` per seed.

:func:`run` returns a :class:`Benchmark`: ``records`` (one tidy dict per policy, maneuver, noise,
seed and follower), ``series`` (error time series and paths, for plots), and the methods
``summary()`` (means over seeds), ``markdown()``, ``write_csv``, ``write_json`` and ``plot``.

Metrics of one follower in one episode (:mod:`agents.metrics`; image-plane units, seconds):

==================  =============================================================================
``rms``             RMS of the formation error ``e = |p - p*|`` over the episode (until it ends)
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

For chains, the summary adds per-follower peaks and ``amplification``: the last follower's peak
over the first follower's (> 1: errors grow down the chain; undefined, NaN, when the first
follower's peak is below 1e-3).

>>> bench = run(["fl-speed"], ["paper"], seeds=[0], noise_levels=[0.0], max_steps=40, progress=False)
>>> [r["policy"] for r in bench.records], bench.records[0]["steps"]
(['fl-speed'], 40)
"""

from __future__ import annotations

import csv
import importlib
import json
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents import metrics
from vfl_env.sim.end_reason import EndReason

__all__ = ["run", "Benchmark", "DEFAULT_POLICIES", "DEFAULT_MANEUVERS", "DEFAULT_SEEDS",
           "DEFAULT_NOISE", "resolve_maneuver", "policy_env_keywords"]

#: the shipped learned follower, and the baselines (fl-full runs with leader_velocity="known")
DEFAULT_POLICIES = ("pretrained", "fl-full", "fl-speed", "fl-none", "observer")
#: the paper's maneuver and the held-out ones (never seen in training)
DEFAULT_MANEUVERS = ("paper", "weave", "figure_eight", "stop_and_go")
DEFAULT_SEEDS = (0, 1, 2, 3, 4)
#: noise-free, and 1 px of pixel noise
DEFAULT_NOISE = (0.0, 1.0)

METRICS = ("rms", "peak", "peak_late", "final", "settling_time", "effort", "action_rate", "collision",
           "lost_sight", "success")


# ----------------------------------------------------------------------------- inputs
def resolve_maneuver(spec: Any) -> tuple[str, Any]:
    """``(name, maneuver)`` from a name, ``"module:function"``, a Maneuver, a callable or a pair."""
    from vfl_env.sim.maneuvers import MANEUVERS

    if isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], str):
        return spec
    if isinstance(spec, str):
        if spec in MANEUVERS:
            return spec, spec
        module, sep, attr = spec.partition(":")
        if sep:
            try:
                fn = getattr(importlib.import_module(module), attr)
            except (ImportError, AttributeError) as exc:
                raise ValueError(
                    f"maneuver {spec!r}: cannot import {attr!r} from {module!r} ({exc})") from exc
            return attr, fn
        raise ValueError(f"maneuver must be one of {sorted(MANEUVERS)} or 'module:function', got {spec!r}")
    if callable(spec) or hasattr(spec, "velocity"):
        name = getattr(spec, "__name__", None) or type(spec).__name__
        return name, spec
    raise ValueError(f"maneuver must be a name, 'module:function', a Maneuver or a callable, got {spec!r}")


def policy_env_keywords(spec: str) -> dict[str, Any]:
    """The env keywords policy ``spec`` needs (its observation settings)."""
    from agents.policies import ENV_REQUIREMENTS

    if spec in ENV_REQUIREMENTS:
        return dict(ENV_REQUIREMENTS[spec])
    if spec == "pretrained" or spec.startswith("sb3:"):
        from agents.sb3_policy import PRETRAINED_DIR, read_meta

        meta = read_meta(PRETRAINED_DIR if spec == "pretrained" else spec[4:])
        return {k: meta[k] for k in ("sensing", "leader_velocity") if k in meta}
    return {}


PolicyLike = str | tuple[str, Callable[[Any], Any]]


def _policy_entry(policy: PolicyLike) -> tuple[str, Callable[[Any], Any], dict[str, Any]]:
    from agents.policies import make_policy

    if isinstance(policy, tuple):
        name, builder = policy
        return name, builder, {}
    return policy, (lambda env, spec=policy: make_policy(spec, env)), policy_env_keywords(policy)


# ----------------------------------------------------------------------------- episodes
def _rollout_vector(build, env_kwargs: dict, seeds: Sequence[int], start: str) -> dict[str, np.ndarray]:
    """All seeds of one (policy, scenario) at once; arrays ``(S, T, ...)``, NaN after an end."""
    from vfl_env import FollowTheLeaderVectorEnv

    env = FollowTheLeaderVectorEnv(num_envs=len(seeds), **env_kwargs)
    policy = build(env)
    cfg = env.config
    options = {"relative_state": np.r_[cfg.zeta * cfg.slots[0], 0.0]} if start == "slot" else None
    obs, info = env.reset(seed=[int(s) for s in seeds], options=options)
    s, horizon = len(seeds), cfg.horizon
    out = {
        "error": np.full((s, horizon + 1, 1), np.nan),
        "action": np.full((s, horizon, 1, 2), np.nan),
        "leader_xy": np.full((s, horizon + 1, 2), np.nan),
        "follower_xy": np.full((s, horizon + 1, 1, 2), np.nan),
        "image_xy": np.full((s, horizon + 1, 1, 2), np.nan),
    }
    out["error"][:, 0, 0] = info["formation_error"]
    out["leader_xy"][:, 0] = info["leader_pose"][:, :2]
    out["follower_xy"][:, 0, 0] = info["follower_pose"][:, :2]
    out["image_xy"][:, 0, 0] = info["relative_state"][:, :2] / cfg.zeta
    steps = np.zeros(s, dtype=int)
    reason = np.zeros(s, dtype=np.int64)
    live = np.ones(s, dtype=bool)
    state, first = None, True
    for k in range(horizon):
        action, state = policy.predict(obs, state=state, episode_start=np.full(s, first), deterministic=True)
        first = False
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(s, 2), -1.0, 1.0)
        obs, _, terminated, truncated, info = env.step(action)
        rows = np.flatnonzero(live)
        out["action"][rows, k, 0] = action[rows]
        out["error"][rows, k + 1, 0] = info["formation_error"][rows]
        out["leader_xy"][rows, k + 1] = info["leader_pose"][rows, :2]
        out["follower_xy"][rows, k + 1, 0] = info["follower_pose"][rows, :2]
        out["image_xy"][rows, k + 1, 0] = info["relative_state"][rows, :2] / cfg.zeta
        steps[rows] = k + 1
        done = (terminated | truncated) & live
        reason[done] = info["end_reason"][done]
        live &= ~done
        if not live.any():
            break
    env.close()
    out["steps"] = steps
    out["end_reason"] = reason[:, None]
    out["dt"] = cfg.dt
    return out


def _record(k, infos, live, agents, cfg, err, lxy, fxy, ixy) -> None:
    for a in live:
        i = agents.index(a)
        err[k, i] = infos[a]["formation_error"]
        fxy[k, i] = infos[a]["follower_pose"][:2]
        ixy[k, i] = infos[a]["relative_state"][:2] / cfg.zeta
        if cfg.parents[i] < 0:
            lxy[k] = infos[a]["leader_pose"][:2]


def _rollout_formation(build, env_kwargs: dict, seeds: Sequence[int], start: str) -> dict[str, np.ndarray]:
    """Each seed in its own ParallelEnv run; the policy sees all N followers as a batch."""
    from vfl_env import formation_v0

    runs = []
    for seed in seeds:
        env = formation_v0.parallel_env(**env_kwargs)
        policy = build(env)
        cfg = env.config
        n, agents, horizon = cfg.n_followers, list(env.possible_agents), env.max_cycles
        options = {"relative_state": np.c_[cfg.zeta * cfg.slots, np.zeros(n)]} if start == "slot" else None
        obs, infos = env.reset(seed=int(seed), options=options)
        err = np.full((horizon + 1, n), np.nan)
        act = np.full((horizon, n, 2), np.nan)
        lxy = np.full((horizon + 1, 2), np.nan)
        fxy = np.full((horizon + 1, n, 2), np.nan)
        ixy = np.full((horizon + 1, n, 2), np.nan)
        reason = np.zeros(n, dtype=np.int64)
        steps = np.zeros(n, dtype=int)
        last = np.stack([obs[a] for a in agents])

        _record(0, infos, agents, agents, cfg, err, lxy, fxy, ixy)
        state, first = None, True
        for k in range(horizon):
            if not env.agents:
                break
            action, state = policy.predict(last, state=state, episode_start=np.full(n, first),
                                           deterministic=True)
            first = False
            action = np.clip(np.asarray(action, dtype=np.float32).reshape(n, 2), -1.0, 1.0)
            live = list(env.agents)
            obs, _, term, trunc, infos = env.step({a: action[agents.index(a)] for a in live})
            for a in live:
                i = agents.index(a)
                act[k, i] = action[i]
                last[i] = obs[a]
                steps[i] = k + 1
                if term[a] or trunc[a]:
                    reason[i] = infos[a]["end_reason"]
            _record(k + 1, infos, live, agents, cfg, err, lxy, fxy, ixy)
        env.close()
        runs.append((err, act, lxy, fxy, steps, reason, ixy))
    return {
        "error": np.stack([r[0] for r in runs]),
        "action": np.stack([r[1] for r in runs]),
        "leader_xy": np.stack([r[2] for r in runs]),
        "follower_xy": np.stack([r[3] for r in runs]),
        "image_xy": np.stack([r[6] for r in runs]),
        "steps": np.stack([r[4] for r in runs]),
        "end_reason": np.stack([r[5] for r in runs]),
        "dt": cfg.dt,
    }


def _episode_metrics(err: np.ndarray, act: np.ndarray, steps: int, code: int, dt: float, *,
                     late: float, settle_threshold: float, horizon: int) -> dict[str, Any]:
    # the EndReason code as a label; an episode that lasted (or was cut at the horizon) is "time_limit"
    reason = "" if code in (EndReason.NONE, EndReason.TIME_LIMIT) else EndReason(code).name.lower()
    e = err[: steps + 1]
    t = np.arange(e.size) * dt
    a = act[:steps]
    effort = float(np.mean(np.sum(a * a, axis=-1))) if steps else math.nan
    rate = float(np.sqrt(np.mean(np.sum(np.diff(a, axis=0) ** 2, axis=-1)))) / dt if steps > 1 else math.nan
    ended_early = steps < horizon or reason != ""
    return {
        "rms": metrics.rms(t, e),
        "peak": metrics.peak(t, e),
        "peak_late": metrics.peak(t, e, late),
        "final": metrics.final(e),
        "settling_time": metrics.settling_time(t, e, settle_threshold) if not ended_early else math.inf,
        "effort": effort,
        "action_rate": rate,
        "collision": reason == "collision",
        "lost_sight": reason == "lost_sight",
        "success": not ended_early,
        "steps": int(steps),
        "end_reason": reason or "time_limit",
    }


# ----------------------------------------------------------------------------- the harness
def run(
    policies: Sequence[PolicyLike] = DEFAULT_POLICIES,
    maneuvers: Sequence[Any] = DEFAULT_MANEUVERS,
    seeds: Sequence[int] = DEFAULT_SEEDS,
    noise_levels: Sequence[float] = DEFAULT_NOISE,
    *,
    n_followers: int = 1,
    formation: str = "chain",
    start: str = "random",
    late: float = 5.0,
    settle_threshold: float = 0.05,
    progress: bool = True,
    **config: Any,
) -> Benchmark:
    """Score every policy on every (maneuver, noise level, seed); see the module docstring.

    ``policies``: specs of :func:`agents.policies.make_policy` (``pretrained``, ``sb3:PATH``,
    ``fl-full``, ...) or ``(name, env -> policy)`` pairs.  ``maneuvers``: names, ``"module:function"``,
    Maneuver objects, callables ``t -> (v, w)`` or ``(name, maneuver)`` pairs.  ``start``:
    ``"random"`` (the env's seeded start) or ``"slot"`` (exactly at the desired slot, heading
    aligned).  Other keywords are env config (``dt``, ``max_steps``, ``desired``, ``dropout``, ...).
    """
    from tqdm.auto import tqdm

    if start not in ("random", "slot"):
        raise ValueError(f"start must be 'random' or 'slot', got {start!r}")
    if not seeds:
        raise ValueError("seeds must not be empty")
    entries = [_policy_entry(p) for p in policies]
    scen = [resolve_maneuver(m) for m in maneuvers]
    names = [e[0] for e in entries]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must be distinct, got {names}")
    jobs = [(m, noise, e) for m in scen for noise in noise_levels for e in entries]
    bench = Benchmark(n_followers=n_followers, formation=formation,
                      settings={"seeds": [int(s) for s in seeds],
                                "noise_levels": [float(x) for x in noise_levels],
                                "start": start, "late": late, "settle_threshold": settle_threshold,
                                "config": _jsonable(config)})
    bar = tqdm(jobs, desc="evaluate", unit="run", disable=not progress, leave=False)
    for (mname, maneuver), noise, (pname, build, keywords) in bar:
        bar.set_postfix_str(f"{pname} / {mname} / {noise:g} px")
        kwargs = {**config, "maneuver": maneuver, "noise_std": float(noise), **keywords}
        if n_followers > 1:
            out = _rollout_formation(build, {**kwargs, "n_followers": n_followers, "formation": formation},
                                     seeds, start)
        else:
            out = _rollout_vector(build, kwargs, seeds, start)
        horizon = out["action"].shape[1]
        steps = out["steps"].reshape(len(seeds), -1)
        for j, seed in enumerate(seeds):
            for i in range(out["error"].shape[2]):
                rec = {"policy": pname, "maneuver": mname, "noise_std": float(noise), "seed": int(seed),
                       "follower": i}
                rec.update(_episode_metrics(out["error"][j, :, i], out["action"][j, :, i],
                                            int(steps[j, min(i, steps.shape[1] - 1)]),
                                            int(out["end_reason"][j, i]), out["dt"], late=late,
                                            settle_threshold=settle_threshold, horizon=horizon))
                bench.records.append(rec)
        bench.series[(pname, mname, float(noise))] = {
            "t": np.arange(out["error"].shape[1]) * out["dt"],
            "error": out["error"], "leader_xy": out["leader_xy"], "follower_xy": out["follower_xy"],
            "image_xy": out["image_xy"], "slots": _slots(kwargs, n_followers, formation),
        }
    bar.close()
    return bench


def _slots(kwargs: dict, n_followers: int, formation: str) -> np.ndarray:
    from vfl_env.sim.config import make_config

    keys = ("desired", "r_min", "r_max")
    return make_config(n_followers=n_followers, formation=formation,
                       **{k: kwargs[k] for k in keys if k in kwargs}).slots


# ----------------------------------------------------------------------------- results
def _mean(values: list[float]) -> float:
    vals = [float(v) for v in values]
    if any(math.isinf(v) for v in vals):
        return math.inf
    vals = [v for v in vals if not math.isnan(v)]
    return float(np.mean(vals)) if vals else math.nan


@dataclass
class Benchmark:
    """Results of :func:`run`: tidy ``records`` and time ``series`` keyed by (policy, maneuver, noise)."""

    n_followers: int = 1
    formation: str = "chain"
    settings: dict[str, Any] = field(default_factory=dict)
    records: list[dict[str, Any]] = field(default_factory=list)
    series: dict[tuple[str, str, float], dict[str, np.ndarray]] = field(default_factory=dict)

    @property
    def policies(self) -> list[str]:
        return list(dict.fromkeys(r["policy"] for r in self.records))

    @property
    def maneuvers(self) -> list[str]:
        return list(dict.fromkeys(r["maneuver"] for r in self.records))

    @property
    def noise_levels(self) -> list[float]:
        return list(dict.fromkeys(r["noise_std"] for r in self.records))

    def summary(self) -> list[dict[str, Any]]:
        """One row per (policy, maneuver, noise): metric means over seeds (and followers), rates
        for the booleans; chains add ``peak_f<i>`` and ``amplification``."""
        rows = []
        for noise in self.noise_levels:
            for man in self.maneuvers:
                for pol in self.policies:
                    recs = [r for r in self.records
                            if r["policy"] == pol and r["maneuver"] == man and r["noise_std"] == noise]
                    if not recs:
                        continue
                    row = {"policy": pol, "maneuver": man, "noise_std": noise, "episodes": len(recs)}
                    for m in METRICS:
                        vals = [r[m] for r in recs]
                        row[m] = float(np.mean(vals)) if isinstance(vals[0], bool) else _mean(vals)
                    if self.n_followers > 1:
                        peaks = [_mean([r["peak"] for r in recs if r["follower"] == i])
                                 for i in range(self.n_followers)]
                        for i, p in enumerate(peaks):
                            row[f"peak_f{i}"] = p
                        # undefined when the first follower's peak is ~0 (a ratio of noise)
                        row["amplification"] = peaks[-1] / peaks[0] if peaks[0] >= 1e-3 else math.nan
                    rows.append(row)
        return rows

    def rms_table(self) -> list[dict[str, Any]]:
        """Mean RMS error per (policy, noise) and maneuver, with the mean over maneuvers."""
        out = []
        summary = self.summary()
        for noise in self.noise_levels:
            for pol in self.policies:
                row = {"policy": pol, "noise_std": noise}
                vals = []
                for man in self.maneuvers:
                    v = next(r["rms"] for r in summary if r["policy"] == pol and r["maneuver"] == man
                             and r["noise_std"] == noise)
                    row[man] = v
                    vals.append(v)
                row["mean"] = _mean(vals)
                out.append(row)
        return out

    def markdown(self) -> str:
        """The summary (and an RMS-by-maneuver pivot) as markdown tables."""
        lines = [f"RMS image error |p - p*| by maneuver (mean over {len(self.settings.get('seeds', []))} "
                 "seeds; lower is better):", ""]
        lines += _md_table(self.rms_table(), ["policy", "noise_std", *self.maneuvers, "mean"])
        lines += ["", "All metrics (means over seeds; collision, lost_sight and success are rates):", ""]
        cols = ["policy", "maneuver", "noise_std", *METRICS]
        if self.n_followers > 1:
            cols += [f"peak_f{i}" for i in range(self.n_followers)] + ["amplification"]
        lines += _md_table(self.summary(), cols)
        return "\n".join(lines) + "\n"

    def write_csv(self, path: str | Path, summary: bool = False) -> None:
        """The records (or the summary) as CSV."""
        rows = self.summary() if summary else self.records
        if not rows:
            raise ValueError("no results to write")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)

    def to_dict(self) -> dict[str, Any]:
        return {"n_followers": self.n_followers, "formation": self.formation, "settings": self.settings,
                "summary": _jsonable(self.summary()), "rms_table": _jsonable(self.rms_table()),
                "records": _jsonable(self.records)}

    def write_json(self, path: str | Path) -> None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    def plot(self, out_dir: str | Path) -> list[Path]:
        """PNGs: error vs time per policy, and trajectories, one of each per noise level."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for noise in self.noise_levels:
            tag = f"noise{noise:g}px".replace(".", "p")
            files.append(plot_errors(self, noise, out / f"error_{tag}.png"))
            files.append(plot_trajectories(self, noise, out / f"trajectories_{tag}.png"))
        return files


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isinf(v):
            return "inf"
        if math.isnan(v):
            return "-"
        return f"{v:.3f}" if abs(v) < 100 else f"{v:.1f}"
    return str(v)


def _md_table(rows: list[dict[str, Any]], cols: list[str]) -> list[str]:
    out = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" if c in ("policy", "maneuver") else "---:"
                                                           for c in cols) + "|"]
    for r in rows:
        out.append("| " + " | ".join(f"{r[c]:g}" if c == "noise_std" else _fmt(r.get(c, ""))
                                     for c in cols) + " |")
    return out


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else None)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, (str, int, bool)) or value is None:
        return value
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return repr(value)


# ----------------------------------------------------------------------------- plots
def _save(fig, path: Path, dpi: int) -> None:
    """Save as PNG, palette-quantised (4-5x smaller for noisy traces) when Pillow is installed."""
    import io

    import matplotlib.pyplot as plt

    try:
        from PIL import Image
    except ImportError:
        fig.savefig(path, dpi=dpi)
    else:
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format="png")
        buf.seek(0)
        Image.open(buf).convert("RGB").quantize(colors=96).save(path, optimize=True)
    plt.close(fig)


def _grid(n: int) -> tuple[int, int]:  # panels for n maneuvers
    cols = min(n, 2)
    return math.ceil(n / cols), cols


def _colors(policies: list[str]) -> dict[str, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {p: cmap(i % 10) for i, p in enumerate(policies)}


def plot_errors(bench: Benchmark, noise: float, path: Path) -> Path:
    """Formation error vs time, one panel per maneuver, one line per policy (median over seeds,
    band: min to max; for formations the worst follower)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mans, pols = bench.maneuvers, bench.policies
    rows, cols = _grid(len(mans))
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 3.4 * rows), squeeze=False, sharex=True)
    colors = _colors(pols)
    for ax, man in zip(axes.flat, mans):
        for pol in pols:
            s = bench.series.get((pol, man, noise))
            if s is None:
                continue
            err = np.nanmax(s["error"], axis=2) if s["error"].shape[2] > 1 else s["error"][:, :, 0]
            with warnings.catch_warnings():  # all-NaN columns after every seed's episode ended
                warnings.simplefilter("ignore", RuntimeWarning)
                med, lo, hi = np.nanmedian(err, 0), np.nanmin(err, 0), np.nanmax(err, 0)
            ax.plot(s["t"], med, color=colors[pol], lw=1.4, label=pol)
            ax.fill_between(s["t"], lo, hi, color=colors[pol], alpha=0.15, lw=0)
        ax.set_title(man)
        ax.grid(alpha=0.3)
        ax.set_ylabel("error |p - p*| (log)")
        ax.set_yscale("log")
        ax.set_ylim(2e-3, 3.0)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    for ax in list(axes.flat)[len(mans):]:
        ax.set_visible(False)
    who = "worst follower, " if bench.n_followers > 1 else ""
    fig.suptitle(f"Formation error, pixel noise {noise:g} px ({who}median over "
                 f"{len(bench.settings.get('seeds', []))} seeds, band min-max)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(pols), frameon=False)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    _save(fig, path, dpi=100)
    return path


def plot_trajectories(bench: Benchmark, noise: float, path: Path, seed_index: int = 0,
                      zoom: float = 0.5) -> Path:
    """Per maneuver, for the first seed: the world paths from above (leader black, one line per
    policy), and beside them the leader's image-plane position p within ``zoom`` of the slot p*
    (what the error measures; the paths of good followers overlap at world scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mans, pols = bench.maneuvers, bench.policies
    colors = _colors(pols)
    styles = ["-", "--", "-.", ":"]
    fig, axes = plt.subplots(len(mans), 2, figsize=(12.0, 3.9 * len(mans)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6, 1.0]})
    for (ax, axi), man in zip(axes, mans):
        leader_drawn = False
        for j, pol in enumerate(pols):
            s = bench.series.get((pol, man, noise))
            if s is None:
                continue
            if not leader_drawn:
                lxy = s["leader_xy"][seed_index]
                ax.plot(lxy[:, 0], lxy[:, 1], color="black", lw=2.4, label="leader")
                ax.plot(*lxy[0], "ko", ms=5)
                for slot in s["slots"]:
                    axi.plot(*slot, "k+", ms=16, mew=2.5, zorder=5,
                             label="slot p*" if slot is s["slots"][0] else None)
                leader_drawn = True
            fxy, ixy = s["follower_xy"][seed_index], s["image_xy"][seed_index]
            for i in range(fxy.shape[1]):
                kw = {"color": colors[pol], "ls": styles[j % len(styles)], "lw": 1.3}
                ax.plot(fxy[:, i, 0], fxy[:, i, 1], label=pol if i == 0 else None, **kw)
                axi.plot(ixy[:, i, 0], ixy[:, i, 1], **kw)
                axi.plot(*ixy[0, i], "o", color=colors[pol], ms=4)
                end = np.flatnonzero(~np.isnan(fxy[:, i, 0]))
                if end.size and end[-1] < fxy.shape[0] - 1:
                    ax.plot(*fxy[end[-1], i], "x", color=colors[pol], ms=9, mew=2)
        ax.set_title(f"{man}: paths")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        axi.set_title(f"{man}: leader's image p (slot p* +- {zoom:g})")
        if leader_drawn:
            centre = s["slots"].mean(axis=0)
            half = zoom + 0.5 * float(np.ptp(s["slots"], axis=0).max())
            axi.set_xlim(centre[0] - half, centre[0] + half)
            axi.set_ylim(centre[1] - half, centre[1] + half)
        axi.set_aspect("equal")
        axi.set_xlabel("p1 (ahead)")
        axi.set_ylabel("p2 (left)")
        for a in (ax, axi):
            a.grid(alpha=0.3)
    seed = bench.settings.get("seeds", [0])[seed_index]
    fig.suptitle(f"Paths, pixel noise {noise:g} px, seed {seed} (dot: start; x: episode ended early)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    h2, l2 = axes[0, 1].get_legend_handles_labels()
    fig.legend(handles + h2, labels + l2, loc="lower center", ncol=len(labels) + len(l2), frameon=False)
    fig.tight_layout(rect=(0, 0.035, 1, 0.97))
    _save(fig, path, dpi=90)
    return path
