"""The measurements behind ``docs/baselines.md``: ``vfl baselines-report [--quick] [--json P]``.

Prints markdown tables (about 8 minutes on 2 shared cores; ``--quick``: 2 seeds, 2 slots):

1. controller 2's gains against the leader speed ``s`` (fixed poles against the LQR), ``dt = 0.05``;
2. controller 2 on the held-out maneuvers at every held-out slot, noise-free and 1 px: the paper's
   design (fixed poles, decaying leader model, linear feed-forward, no ``phi``), the new default and
   ``observer-tuned`` (:func:`agents.benchmark.harness.run`, seeds 0-4), and ``fl-speed`` against
   ``fl-tuned``;
   the tuned settings' own scores on the training distribution (from their JSON files);
3. a slow leader (0.3 m/s) with 1 px of noise: RMS error, lost episodes, share of steps with the turn
   rate at ``w_max``;
4. a steady 0.3 rad/s circle: the late error and the turn-rate estimate per leader model;
5. controller 1's gain against noise: errors in its own frame (separation, bearing) and in the image,
   and turn-rate saturation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.benchmark.distribution import HELD_OUT_MANEUVERS, HELD_OUT_SLOTS
from agents.common.paper import PAPER_SLOT

#: the paper's design, as the options of today's ObserverLinearPolicy
PAPER_DESIGN = {"method": "place", "observer_method": "place", "leader_model": "decaying", "use_phi": False,
                "feedforward": "linear"}


def _observer(**options: Any):
    from baselines import ObserverLinearPolicy

    return lambda env: ObserverLinearPolicy.from_env(env, **options)


def gains_table(speeds=(0.2, 0.3, 0.5, 1.0, 2.0), dt: float = 0.05) -> list[dict[str, Any]]:
    from baselines import ObserverLinearPolicy

    rows = []
    for s in speeds:
        row: dict[str, Any] = {"s": s}
        for name, options in (("place", PAPER_DESIGN), ("lqr", {})):
            d = ObserverLinearPolicy(s=s, dt=dt, sensing="pose", **options).design(np.array(PAPER_SLOT))
            row[f"{name}_w_x3"] = float(d.K[1, 2])
            row[f"{name}_max_K"] = float(np.abs(d.K[:, :3]).max())
            row[f"{name}_max_L"] = float(np.abs(d.L).max())
            row[f"{name}_radius"] = d.radius(dt)
        rows.append(row)
    return rows


def held_out_table(seeds, slots, policies=None) -> list[dict[str, Any]]:
    from agents.benchmark.harness import run

    if policies is None:
        policies = [("paper design", _observer(**PAPER_DESIGN)), "observer", "observer-tuned"]
    rows = []
    for slot in slots:
        bench = run(policies, HELD_OUT_MANEUVERS, seeds=seeds, desired=slot, progress=False)
        for r in bench.rms_table():
            recs = [x for x in bench.records
                    if x["policy"] == r["policy"] and x["noise_std"] == r["noise_std"]]
            rows.append({"slot": list(slot), "policy": r["policy"], "noise_std": r["noise_std"],
                         "rms": r["mean"], "action_rate": float(np.mean([x["action_rate"] for x in recs])),
                         "lost": int(sum(not x["success"] for x in recs)), "episodes": len(recs)})
    return rows


def training_table() -> list[dict[str, Any]]:
    import json

    from agents.policies.tuned import PRETRAINED_DIR

    rows = []
    for policy in ("observer", "fl"):
        d = json.loads((PRETRAINED_DIR / f"{policy}-tuned.json").read_text())
        rows.append({"policy": f"{policy}-tuned", "score": d["score"], "default_score": d["default_score"],
                     "env_steps": d["env_steps"], "command": f"`{d['command']}`"})
    return rows


def _rollouts(cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One batched rollout (:func:`agents.common.rollout.rollout`) of every cell: ``maneuver``,
    ``noise_std``, ``seeds``, ``build`` (a factory env -> policy), ``seconds`` (30), ``dt`` (0.05),
    ``start`` (None: the seeded start).  Per cell: the mean over seeds of the RMS error, the episodes
    lost, the share of steps at ``w_max``, the mean error over the last 200 samples and the policy's
    final state; a follower's samples end where it ends."""
    from agents.common.rollout import Group, rollout
    from vfl_env.sim.config import make_config

    groups = []
    for c in cells:
        dt = c.get("dt", 0.05)
        config = {"maneuver": c["maneuver"], "noise_std": c["noise_std"], "dt": dt,
                  "max_steps": round(c.get("seconds", 30.0) / dt)}
        start = c.get("start")
        groups.append(Group(config, list(c["seeds"]), None if start is None else {"relative_state": start},
                            policy=c["build"]))
    w_max = make_config().w_max
    out = []
    for ep in rollout(None, groups, record=("formation_error", "follower_velocity")):
        # time-major C-ordered arrays, as the reductions below always summed them
        err = np.ascontiguousarray(ep["formation_error"][:, :, 0].T)  # (T + 1, B), NaN after an end
        w = np.ascontiguousarray(ep["follower_velocity"][:, 1:, 0, 1].T)  # (T, B)
        sat = np.where(np.isnan(w), np.nan, np.abs(w) >= 0.999 * w_max)
        lost = (ep.end_reason[:, 0] > 0) & (ep.end_reason[:, 0] < 4)
        out.append({"rms": float(np.mean(np.sqrt(np.nanmean(err**2, axis=0)))), "lost": int(lost.sum()),
                    "w_saturated": float(np.nanmean(sat)), "late_error": float(np.nanmean(err[-200:])),
                    "state": ep.final_state})
    return out


def slow_table(seeds) -> list[dict[str, Any]]:
    from agents.policies import make_policy
    from vfl_env.sim.maneuvers import Paper, Straight

    designs = [("paper design", _observer(**PAPER_DESIGN)), ("observer", _observer()),
               ("observer-tuned", lambda env: make_policy("observer-tuned", env))]
    maneuvers = (("straight 0.3 m/s", Straight(speed=0.3)), ("paper 0.3 m/s", Paper(speed=0.3)),
                 ("paper 1 m/s", Paper(speed=1.0)))
    cells = [(name, pname, {"maneuver": maneuver, "noise_std": 1.0, "seeds": seeds, "build": build})
             for name, maneuver in maneuvers for pname, build in designs]
    return [{"maneuver": name, "policy": pname, "rms": out["rms"], "lost": out["lost"],
             "episodes": len(seeds), "w_saturated": out["w_saturated"]}
            for (name, pname, _), out in zip(cells, _rollouts([c for *_, c in cells]))]


def circle_table() -> list[dict[str, Any]]:
    from vfl_env.sim.maneuvers import Circle

    designs = (("paper design", PAPER_DESIGN), ("decaying", {"leader_model": "decaying"}),
               ("random_walk (default)", {}), ("random_walk, linear feed-forward", {"feedforward": "linear"}))
    cells = [{"maneuver": Circle(speed=1.0, turn_rate=0.3), "noise_std": 0.0, "seeds": [0],
              "build": _observer(**options), "seconds": 40.0, "start": (*PAPER_SLOT, 0.0)}
             for _, options in designs]
    return [{"design": name, "late_error": out["late_error"], "w_l_estimate": float(out["state"][0, 4])}
            for (name, _), out in zip(designs, _rollouts(cells))]


def fl_table(seeds, gains=(3.0, 2.0, 1.5, 1.0)) -> list[dict[str, Any]]:
    """Controller 1's gain against noise, from t = 5 s: every row's samples through the env's
    autoresets, as the table always took them (none of its episodes ends early at these settings)."""
    from agents.common.rollout import Group, rollout
    from baselines import FeedbackLinearizationPolicy
    from vfl_env.sim.kinematics import wrap_angle
    from vfl_env.sim.separation_bearing import separation_bearing

    def factory(gain: float):
        return lambda env: FeedbackLinearizationPolicy.from_env(env, gain=np.diag([3.0, gain]))

    from vfl_env.sim.config import make_config

    cells = [(maneuver, noise, gain) for maneuver in ("paper", "weave") for noise in (0.0, 1.0)
             for gain in gains]
    groups = [Group({"maneuver": maneuver, "noise_std": noise, "dt": 0.05}, list(seeds), policy=factory(gain))
              for maneuver, noise, gain in cells]
    c = make_config(maneuver="paper", dt=0.05)
    horizon, dt, w_max = c.horizon, c.dt, c.w_max
    z_star = separation_bearing(np.r_[np.asarray(c.slots[0]) * c.zeta, 0.0])
    episodes = rollout(None, groups, steps=horizon,
                       record=("relative_state", "formation_error", "follower_velocity"))

    def rms(x):  # over a time-major C-ordered (K, B) array, as the table always summed it
        return float(np.sqrt(np.mean(np.square(np.ascontiguousarray(x)))))

    def late(x: np.ndarray) -> np.ndarray:  # (B, T + 1, ...) -> the samples after step k, k dt >= 5 s
        return np.ascontiguousarray(np.moveaxis(x[:, 1:][:, np.arange(horizon) * dt >= 5.0], 0, 1))

    rows = []
    for (maneuver, noise, gain), ep in zip(cells, episodes):
        z = separation_bearing(late(ep["relative_state"][:, :, 0]))  # (K, B, 2)
        w = np.ascontiguousarray(ep["follower_velocity"][:, 1:, 0, 1].T)  # (T, B)
        rows.append({"maneuver": maneuver, "noise_std": noise, "gain_psi": gain,
                     "r_error": rms(z[..., 0] - z_star[0]),
                     "psi_error": rms(wrap_angle(z[..., 1] - z_star[1])),
                     "image_error": rms(late(ep["formation_error"][:, :, 0])),
                     "w_saturated": float(np.mean(np.abs(w) >= 0.999 * w_max))})
    return rows


def _md(rows: list[dict[str, Any]], cols: list[str]) -> str:
    def cell(v):
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(cell(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def report(quick: bool = False, json_path: str | None = None) -> dict[str, Any]:
    """Print the tables as markdown (``quick``: 2 seeds, 2 slots); write them to ``json_path`` too if
    given; the tables."""
    seeds = [0, 1] if quick else [0, 1, 2, 3, 4]
    slots = HELD_OUT_SLOTS[:2] if quick else HELD_OUT_SLOTS
    out = {"gains": gains_table(), "held_out": held_out_table(seeds, slots),
           "held_out_fl": held_out_table(seeds, slots, ["fl-speed", "fl-tuned"]),
           "training": training_table(), "slow": slow_table(seeds), "circle": circle_table(),
           "fl": fl_table(seeds)}
    print("## Controller 2 gains against s (slot (1.5, 1), dt 0.05)\n")
    print(_md(out["gains"], list(out["gains"][0])))
    print("\n## Controller 2 on the held-out maneuvers (mean over maneuvers and seeds)\n")
    print(_md(out["held_out"], ["slot", "policy", "noise_std", "rms", "action_rate", "lost", "episodes"]))
    print(_md(out["held_out_fl"], ["slot", "policy", "noise_std", "rms", "action_rate", "lost", "episodes"]))
    print("\n## Tuned settings on the training distribution (validation scenarios of vfl tune)\n")
    print(_md(out["training"], ["policy", "score", "default_score", "env_steps", "command"]))
    print("\n## A slow leader, 1 px\n")
    print(_md(out["slow"], ["maneuver", "policy", "rms", "lost", "episodes", "w_saturated"]))
    print("\n## Steady 0.3 rad/s circle at 1 m/s, dt 0.05, last 10 s of 40\n")
    print(_md(out["circle"], ["design", "late_error", "w_l_estimate"]))
    print("\n## Controller 1, K = diag(3, gain_psi), from t = 5 s\n")
    print(_md(out["fl"], ["maneuver", "noise_std", "gain_psi", "r_error", "psi_error", "image_error",
                          "w_saturated"]))
    if json_path:
        from agents.common.paths import write_json

        write_json(json_path, out, sort_keys=True)
    return out
