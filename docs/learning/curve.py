"""Print a vfl train run's validation curve next to what drifts (SB3's logs/progress.csv), and copy the
run's small files into docs/learning/runs/<name>/ (with --copy).

    python docs/learning/curve.py /work/runs/RUN [--copy]
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

SMALL = ("train_args.json", "validation.csv", "validation64.csv", "held_out_eval.json", "summary.json",
         "best/best.json", "diag/held_out_diag.md")
#: SB3 PPO's columns of progress.csv shown next to each validation row
SHOWN = ("train/learning_rate", "train/std", "train/value_loss", "train/clip_fraction", "train/approx_kl",
         "train/explained_variance", "train/entropy_loss", "rollout/ep_rew_mean")


def _progress(run: Path) -> list[dict[str, str]]:
    rows = []
    for path in sorted((run / "logs").glob("progress*.csv")):
        with open(path, newline="") as fh:
            rows.extend(r for r in csv.DictReader(fh) if r.get("time/total_timesteps"))
    return rows


def _at(rows: list[dict[str, str]], steps: int) -> dict[str, str]:
    """The last training row at or before ``steps`` that has training losses."""
    best = {}
    for r in rows:
        if r.get("train/value_loss") and int(float(r["time/total_timesteps"])) <= steps:
            best = r
    return best


def summarize(run: Path) -> dict:
    with open(run / "validation.csv", newline="") as fh:
        val = list(csv.DictReader(fh))
    prog = _progress(run)
    head = ("steps", "rms0", "rms1", "lost", "score", "log_std", "ret_std", "err_std") + tuple(
        s.split("/")[1][:10] for s in SHOWN)
    print(" ".join(f"{h:>10s}" for h in head))
    for v in val:
        p = _at(prog, int(v["env_steps"]))
        cells = [v["env_steps"], v["rms_noise0"], v["rms_noise1"], v["lost"], v["score"], v["log_std_v"],
                 v["ret_std"], v["obs_err_std"]] + [p.get(s, "") for s in SHOWN]
        print(" ".join(f"{_fmt(c):>10s}" for c in cells) + ("  *" if v["best"] == "1" else ""))
    best = min(val, key=lambda v: (int(v["lost"]), float(v["score"])))
    last = val[-1]
    out = {"best": {k: best[k] for k in ("env_steps", "rms_noise0", "rms_noise1", "lost", "score")},
           "last": {k: last[k] for k in ("env_steps", "rms_noise0", "rms_noise1", "lost", "score")}}
    print(json.dumps(out))
    return out


def _fmt(c: str) -> str:
    try:
        x = float(c)
    except ValueError:
        return c
    return f"{x:.0f}" if x.is_integer() and abs(x) >= 10 else f"{x:.4g}"


def copy_small(run: Path, dest_root: Path) -> Path:
    dest = dest_root / run.name
    for name in SMALL:
        src = run / name
        if src.is_file():
            target = dest / name.replace("/", "_")
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, target)
    return dest


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("run", type=Path)
    parser.add_argument("--copy", action="store_true")
    ns = parser.parse_args()
    summarize(ns.run)
    if ns.copy:
        print(copy_small(ns.run, Path(__file__).parent / "runs"))
