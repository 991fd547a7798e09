"""Soak test: many env steps over mixed maneuvers, noise, dropout, starts and both paper controllers.

``vfl soak --steps 1000000 --out docs/soak/`` runs chunks of ``--chunk`` batched steps
of ``--num-envs`` envs; each chunk draws one setting (env kind: FollowTheLeaderVectorEnv or a
3-follower FormationVectorEnv; controller: ObserverLinearPolicy or FeedbackLinearizationPolicy;
maneuver; noise; dropout, 0.9 in some chunks to force long dropout streaks; start: random, near
``r_min`` or near ``r_max``) and checks, at every step:

- observations, rewards and the controller's actions and state are finite, observations inside the
  observation space's bounds;
- no drift between the world poses and the relative state: ``relative_state`` recomputed from
  ``info["leader_pose"]`` and ``info["follower_pose"]`` with :func:`vfl_env.sim.kinematics.relative_state`
  equals ``info["relative_state"]``.

It writes ``soak.json`` (the summary, per-chunk records) and ``soak.png`` (what it checked), both
atomically, and exits 1 if any check failed.  Steps counted are env steps (one per env per batched
step; a formation env step moves 3 followers).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from agents.common.paper import PAPER_SLOT
from agents.common.paths import save_figure, write_json
from baselines import FeedbackLinearizationPolicy, ObserverLinearPolicy
from vfl_env.sim.end_reason import EndReason
from vfl_env.sim.kinematics import relative_state, wrap_angle

__all__ = ["run_soak", "replot"]

MANEUVERS = ("paper", "straight", "circle", "weave", "figure_eight", "stop_and_go", "random")
NOISE = (0.0, 1.0, 3.0)
DROPOUT = (0.0, 0.3, 0.9)
STARTS = ("random", "near_r_min", "near_r_max")
KINDS = ("vector", "formation")
CONTROLLERS = {"observer_linear": ObserverLinearPolicy, "feedback_linearization": FeedbackLinearizationPolicy}
DRIFT_TOL = 1e-9
"""Largest allowed |recomputed - reported| relative state (m, rad)."""


def _setting(rng: np.random.Generator, k: int) -> dict:
    """Chunk ``k``'s setting: the controller, kind and start cycle so that each appears evenly;
    feedback linearization needs ``sensing="pose"`` (the observer also runs on ``"position"``)."""
    s = {
        "start": STARTS[k % 3],
        "controller": list(CONTROLLERS)[(k // 3) % 2],
        "kind": KINDS[(k // 6) % 2],
        "maneuver": str(rng.choice(MANEUVERS)),
        "noise_std": float(rng.choice(NOISE)),
        "dropout": float(rng.choice(DROPOUT)),
        "sensing": str(rng.choice(["pose", "position"])),
    }
    if s["controller"] == "feedback_linearization":
        s["sensing"] = "pose"
    return s


def _config(s: dict) -> dict:
    """The env keywords of setting ``s`` (a FormationVectorEnv of 3 followers for ``kind="formation"``)."""
    config = {"maneuver": s["maneuver"], "noise_std": s["noise_std"], "dropout": s["dropout"],
              "sensing": s["sensing"], "max_steps": 200}
    if s["kind"] == "formation":
        config.update(n_followers=3, formation="chain", desired=PAPER_SLOT)
    return config


def _start_options(config, start: str) -> dict | None:
    """An exact start 5 % inside r_min or r_max along the slot's direction (image plane, zeta = 1)
    for an env of ``config`` (a WorldConfig)."""
    if start == "random":
        return None
    c = config
    slot = c.slots[0]
    sep = 1.05 * c.r_min if start == "near_r_min" else 0.95 * c.r_max
    x12 = slot / np.linalg.norm(slot) * sep * c.zeta
    return {"relative_state": (float(x12[0]), float(x12[1]), 0.0)}


class _Checks:
    """The per-step checks of one chunk, as the rollout's callback (see the module docstring)."""

    def __init__(self):
        self.rec = {"drift": 0.0, "obs_abs": 0.0, "obs_frac": 0.0, "nonfinite": 0, "out_of_bounds": 0,
                    "bad_controller": 0, "streak": 0, "sep_min": np.inf, "sep_max": 0.0,
                    "ends": {r.name: 0 for r in EndReason if r}, "steps": 0}

    def __call__(self, step) -> None:
        if step.k == 0:
            env = step.env
            self.low, self.high = env.single_observation_space.low, env.single_observation_space.high
            self.delta, self.zeta = env.config.delta, env.config.zeta
            self.shape = step.obs.shape[:-1]  # (B,) or (B, N)
            self.streak = np.zeros(self.shape, dtype=np.int64)
            return
        rec, obs, info, state = self.rec, step.obs, step.info, step.state
        if not (np.all(np.isfinite(step.action)) and (state is None or np.all(np.isfinite(state)))):
            rec["bad_controller"] += 1
        rec["steps"] += self.shape[0]
        rec["nonfinite"] += int(not (np.all(np.isfinite(obs)) and np.all(np.isfinite(step.reward))))
        rec["out_of_bounds"] += int(np.any(obs < self.low) or np.any(obs > self.high))
        rec["obs_abs"] = max(rec["obs_abs"], float(np.max(np.abs(obs))))
        rec["obs_frac"] = max(rec["obs_frac"], float(np.max(np.abs(obs) / self.high)))
        rel = relative_state(info["leader_pose"], info["follower_pose"], self.delta)
        diff = np.abs(rel - info["relative_state"])
        diff[..., 2] = np.abs(wrap_angle(rel[..., 2] - info["relative_state"][..., 2]))
        rec["drift"] = max(rec["drift"], float(np.max(diff)))
        live = info["agent_mask"] | (info["end_reason"] != 0) if "agent_mask" in info else slice(None)
        sep = np.hypot(info["relative_state"][..., 0], info["relative_state"][..., 1])[live] / self.zeta
        if sep.size:
            rec["sep_min"] = min(rec["sep_min"], float(sep.min()))
            rec["sep_max"] = max(rec["sep_max"], float(sep.max()))
        self.streak = np.where(info["visible"], 0, self.streak + 1)
        rec["streak"] = max(rec["streak"], int(self.streak.max()))
        codes, counts = np.unique(info["end_reason"], return_counts=True)
        for code, count in zip(codes.tolist(), counts.tolist()):
            if code:
                rec["ends"][EndReason(code).name] += count
        done = step.terminated | step.truncated
        if done.ndim == 2:  # a formation copy restarts when all its followers have ended
            done = np.repeat(~info["agent_mask"].any(axis=1), self.shape[1])
        self.streak[done.reshape(self.shape)] = 0


def _chunk(s: dict, num_envs: int, steps: int, seed: int) -> dict:
    """One chunk: ``steps`` batched steps of setting ``s`` through the envs' autoresets (NEXT_STEP:
    the controller restarts over the ending step and the next), as one fixed-step rollout
    (:func:`agents.common.rollout.rollout`, ``steps=K``); row i seeded ``seed + i``."""
    from agents.common.rollout import Group, rollout
    from vfl_env.sim.config import make_config

    config = _config(s)
    world = make_config(**config)
    checks = _Checks()
    rollout(CONTROLLERS[s["controller"]].from_env,
            [Group(config, [seed + i for i in range(num_envs)], _start_options(world, s["start"]))],
            steps=steps, record=(), callback=checks)
    return {**s, "seed": seed, "r_min": world.r_min, "r_max": world.r_max, **checks.rec}


def run_soak(steps: int, out: str | Path, num_envs: int = 32, chunk: int = 250, seed: int = 0,
             log=print) -> dict:
    """Run at least ``steps`` env steps; write ``soak.json`` and ``soak.png`` into ``out``."""
    if steps < 1 or num_envs < 1 or chunk < 1:
        raise ValueError(f"steps, num_envs and chunk must be >= 1, got {steps}, {num_envs}, {chunk}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not os.access(out, os.W_OK):
        raise ValueError(f"--out {str(out)!r} is not a writable folder")
    rng = np.random.default_rng(seed)
    chunks, total, t0 = [], 0, time.perf_counter()
    k = 0
    while total < steps:
        n = min(chunk, -(-(steps - total) // num_envs))
        rec = _chunk(_setting(rng, k), num_envs, n, seed + 1000 * k)
        chunks.append(rec)
        total += rec["steps"]
        k += 1
        if k % 20 == 0:
            log(f"  {total} steps, {time.perf_counter() - t0:.0f} s, max drift "
                f"{max(c['drift'] for c in chunks):.2e}")
    wall = time.perf_counter() - t0
    ends = {name: sum(c["ends"][name] for c in chunks) for name in chunks[0]["ends"]}
    summary = {
        "command": f"vfl soak --steps {steps} --num-envs {num_envs} --chunk {chunk} --seed {seed}",
        "env_steps": total,
        "follower_steps": sum(c["steps"] * (3 if c["kind"] == "formation" else 1) for c in chunks),
        "chunks": len(chunks),
        "wall_s": round(wall, 1),
        "max_drift": max(c["drift"] for c in chunks),
        "drift_tol": DRIFT_TOL,
        "max_abs_obs": max(c["obs_abs"] for c in chunks),
        "max_obs_over_bound": max(c["obs_frac"] for c in chunks),
        "separation_range": [min(c["sep_min"] for c in chunks), max(c["sep_max"] for c in chunks)],
        "nonfinite_steps": sum(c["nonfinite"] for c in chunks),
        "out_of_bounds_steps": sum(c["out_of_bounds"] for c in chunks),
        "bad_controller_steps": sum(c["bad_controller"] for c in chunks),
        "longest_dropout_streak": max(c["streak"] for c in chunks),
        "ends": ends,
        "per_chunk": chunks,
    }
    summary["ok"] = bool(summary["max_drift"] <= DRIFT_TOL and summary["nonfinite_steps"] == 0
                         and summary["out_of_bounds_steps"] == 0 and summary["bad_controller_steps"] == 0)
    write_json(out / "soak.json", summary)
    _write_figure(out / "soak.png", summary)
    return summary


def _write_figure(path: Path, summary: dict) -> None:
    """(Over ~60 lines: one figure, panel by panel.)"""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import EngFormatter

    chunks = summary["per_chunk"]
    x = np.cumsum([c["steps"] for c in chunks])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.4))
    ax = axes[0, 0]
    ax.semilogy(x, [max(c["drift"], 1e-18) for c in chunks], ".", ms=3, label="a chunk's largest drift")
    ax.axhline(DRIFT_TOL, color="r", lw=1, label=f"tolerance {DRIFT_TOL:g}")
    ax.set_title("drift: max |relative_state(poses) - info relative_state| per chunk", fontsize=9)
    ax.set_ylabel("drift (m or rad, log; 1e-18: exactly 0)")
    ax.legend(fontsize=8, loc="center right")
    ax = axes[0, 1]
    for ctrl, mark in zip(CONTROLLERS, "ox"):
        sel = [(xi, c["sep_min"], c["sep_max"]) for xi, c in zip(x, chunks) if c["controller"] == ctrl]
        if not sel:  # a short run may not reach both controllers
            continue
        xs, lo, hi = zip(*sel)
        line = ax.plot(xs, lo, mark, ms=3, label=f"{ctrl}: a chunk's min and max")[0]
        ax.plot(xs, hi, mark, ms=3, color=line.get_color())
    r_min, r_max = chunks[0]["r_min"], chunks[0]["r_max"]
    ax.axhline(r_min, color="r", lw=1, ls="--", label=f"r_min = {r_min} m (collision below)")
    ax.axhline(r_max, color="r", lw=1, label=f"r_max = {r_max} m (sight lost above)")
    ax.set_ylim(0, 1.5 * r_max)
    ax.set_title("exact separation |(x1, x2)| / zeta of live followers per chunk", fontsize=9)
    ax.set_ylabel("separation (m)")
    ax.legend(fontsize=7, loc="upper right", ncol=2)
    ax = axes[1, 0]
    names = list(summary["ends"])
    ax.bar([n.lower() for n in names], [summary["ends"][n] for n in names])
    ax.set_title("episode ends of followers, by end_reason", fontsize=9)
    ax.set_ylabel("follower episodes")
    ax.tick_params(axis="x", labelsize=8)
    ax = axes[1, 1]
    for drop, mark in zip(DROPOUT, "o^s"):
        sel = [(xi, c["streak"]) for xi, c in zip(x, chunks) if c["dropout"] == drop]
        if sel:
            ax.plot(*zip(*sel), mark, ms=3, label=f"dropout {drop:g}")
    ax.set_yscale("symlog")
    bad = summary["bad_controller_steps"]
    verdict = "controller outputs finite throughout" if bad == 0 else f"{bad} steps of bad controller output"
    ax.set_title(f"longest dropout streak per chunk; {verdict}", fontsize=9)
    ax.set_ylabel("steps without markers (symlog)")
    ax.legend(fontsize=8, loc="center right")
    for a in (axes[0, 0], axes[0, 1], axes[1, 1]):
        a.set_xlabel("env steps so far")
        a.xaxis.set_major_formatter(EngFormatter(sep=""))
        a.grid(alpha=0.3)
    checks = "every check passed" if summary["ok"] else "SOME CHECK FAILED"
    fig.suptitle(f"soak: {summary['env_steps']:,} env steps in {summary['chunks']} chunks, "
                 f"{summary['wall_s']:.0f} s wall; max drift {summary['max_drift']:.1e}, "
                 f"non-finite steps {summary['nonfinite_steps']}, observations out of bounds "
                 f"{summary['out_of_bounds_steps']}, bad controller outputs "
                 f"{summary['bad_controller_steps']}: {checks}", fontsize=9)
    fig.tight_layout()
    try:
        save_figure(fig, path, format="png", dpi=90)
    finally:
        plt.close(fig)


def replot(out: str | Path) -> dict:
    """Redraw ``out/soak.png`` from ``out/soak.json``; the summary read."""
    summary = json.loads((Path(out) / "soak.json").read_text())
    _write_figure(Path(out) / "soak.png", summary)
    return summary
