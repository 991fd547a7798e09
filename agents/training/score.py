"""The held-out score ``vfl train`` reports at the end: the trained model next to the best tuned baseline.

Both run through :func:`agents.benchmark.harness.run` on the held-out scenarios (:data:`HELD_OUT_MANEUVERS` x
:data:`HELD_OUT_SLOTS` of :mod:`agents.benchmark.distribution`, never seen in training), with the same seeds,
starts and noise (common random numbers), the model through its ``sb3:SAVE_DIR`` spec and the baseline
as :data:`BASELINE` (controller 2 with the settings ``vfl tune`` chose on the training distribution).
The score of a policy at a noise level is the mean image-plane RMS error over every scenario and seed
(lower is better), with a 95 % t-interval over seeds (:meth:`agents.benchmark.results.Benchmark.ranking`).
The baseline's episodes run in a second process while the model's run in this one (the two take
about the same time, and neither depends on the other).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from agents.benchmark.distribution import HELD_OUT_MANEUVERS, HELD_OUT_SLOTS

__all__ = ["BASELINE", "held_out_score", "score_lines"]

#: the tuned baseline the trained model is compared with (the best of the tuned baselines)
BASELINE = "observer-tuned"


def held_out_score(save_dir: str | Path, *, seeds: int, noise_levels=(0.0, 1.0), n_followers: int = 1,
                   formation: str = "chain", max_steps: int | None = None,
                   progress: bool = False) -> dict[str, Any]:
    """Score the model saved in ``save_dir`` and :data:`BASELINE` on the held-out scenarios with seeds
    ``0 .. seeds-1``; the records go to ``save_dir/held_out.json``.  Returns the summary block."""
    from agents.benchmark.harness import run
    from agents.benchmark.results import jsonable

    save = Path(save_dir)
    model = f"sb3:{save}"
    config = {} if max_steps is None else {"max_steps": int(max_steps)}
    scenarios = dict(maneuvers=HELD_OUT_MANEUVERS, seeds=range(int(seeds)), noise_levels=tuple(noise_levels),
                     slots=HELD_OUT_SLOTS, n_followers=n_followers, formation=formation, **config)
    start = time.perf_counter()
    with _worker() as pool:
        baseline = pool.submit(run, [BASELINE], progress=False, **scenarios)
        bench = run([model], progress=progress, **scenarios)
        other = baseline.result()
    bench.records.extend(other.records)
    bench.series.update(other.series)
    bench.write_json(save / "held_out.json")
    rows = []
    for row in bench.ranking():
        rows.append({"policy": "model" if row["policy"] == model else row["policy"],
                     "noise_std": row["noise_std"], "rms": row["rms"], "rms_lo": row["rms_lo"],
                     "rms_hi": row["rms_hi"], "lost": row["lost"], "episodes": row["episodes"]})
    return jsonable({"file": str(save / "held_out.json"), "maneuvers": list(HELD_OUT_MANEUVERS),
            "slots": [list(s) for s in HELD_OUT_SLOTS], "seeds": int(seeds),
            "noise_levels": [float(x) for x in noise_levels], "max_steps": max_steps, "baseline": BASELINE,
            "n_followers": int(n_followers),
            "scores": rows, "wall_time_s": round(time.perf_counter() - start, 1)})


def _worker():
    """One worker process (forked where the platform can: no re-import)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else None)
    return ProcessPoolExecutor(max_workers=1, mp_context=context)


def score_lines(result: dict[str, Any]) -> list[str]:
    """One readable line per noise level, e.g. ``held-out score at 0 px: model 0.0292 [0.0271, 0.0313],
    observer-tuned 0.0268 [...]``, after a line saying what was scored.  Episodes lost are counted per
    follower: a formation's episode of N followers counts N times (``follower-episodes``)."""
    n = len(result["maneuvers"]) * len(result["slots"])
    followers = int(result.get("n_followers", 1))
    seeds = result["seeds"]
    out = [f"held-out score: mean image-plane RMS (lower is better) over {n} scenarios "
           f"({len(result['maneuvers'])} maneuvers x {len(result['slots'])} slots), "
           f"{seeds} seed{'s' if seeds != 1 else ''}, in {result['wall_time_s']:g} s"]
    for noise in result["noise_levels"]:
        parts = []
        for row in (r for r in result["scores"] if r["noise_std"] == noise):
            text = f"{row['policy']} " + ("n/a" if row["rms"] is None else f"{row['rms']:.4f}")
            if row["rms_lo"] is not None and row["rms_hi"] != row["rms_lo"]:  # an interval (> 1 seed)
                text += f" [{row['rms_lo']:.4f}, {row['rms_hi']:.4f}]"
            if row["lost"]:
                text += (f" ({row['lost']} of {row['episodes']} episodes lost)" if followers == 1 else
                         f" ({row['lost']} of {row['episodes']} follower-episodes lost: "
                         f"{row['episodes'] // followers} episodes x {followers} followers)")
            parts.append(text)
        out.append(f"  at {noise:g} px: " + ", ".join(parts))
    return out
