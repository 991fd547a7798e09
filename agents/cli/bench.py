"""``vfl bench``: agent-steps per second of every env kind, as ratios against the peers users would pick.

Ours: the single env, the PettingZoo env (N followers), the VectorEnv at several B, and
FormationVectorEnv (B copies x N followers, plus a sweep of sizes for the plot).  Peers, when
installed: Gymnasium Pendulum-v1 (raw) and CartPole-v1 (vector env), mpe2 simple_spread_v4, VMAS
navigation on CPU with one torch thread.  Medians of interleaved repeats; then SB3 PPO training
frames per second on our envs and on Pendulum-v1; the thread scaling of the formation kernel
(VFL_ENV_THREADS, one subprocess per count); and the main job, the default ``vfl evaluate``, timed with
one worker and with every core.  See ``agents/tools/bench.py`` and docs/bench/README.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_SWEEP = "1x5,4x5,16x5,64x5,256x5,4096x5,16x1,16x20,16x80,16x320"


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="throughput of every env kind against Gymnasium, mpe2 and VMAS peers",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=1.0,
                   help="target length of each timed run, seconds (> 0; runs under 0.2 s are flagged; "
                        "default %(default)s)")
    p.add_argument("--repeats", type=int, default=3,
                   help="interleaved repeats per case, >= 3 (the median is reported; default %(default)s)")
    p.add_argument("--vector-batches", default="1,64,1024,16384",
                   help="comma-separated B of the VectorEnv rows (default %(default)s)")
    p.add_argument("--peer-batch", type=int, default=1024,
                   help="B at which the VectorEnv meets CartPole-v1's vector env (default %(default)s)")
    p.add_argument("--formation", default="1024x5",
                   help="BxN of the FormationVectorEnv row that meets VMAS (default %(default)s)")
    p.add_argument("--sweep", default=DEFAULT_SWEEP,
                   help="comma-separated BxN sizes of FormationVectorEnv for the plot, or '' for none "
                        "(default %(default)s)")
    p.add_argument("--n-followers", type=int, default=5,
                   help="N of the PettingZoo row (default %(default)s)")
    p.add_argument("--peers", default="pendulum,cartpole,mpe2,vmas",
                   help="comma-separated peers to time, of pendulum, cartpole, mpe2, vmas, or '' for none "
                        "(default %(default)s)")
    p.add_argument("--ppo-steps", type=int, default=4096,
                   help="SB3 PPO training frames per env and repeat; 0 skips PPO (default %(default)s)")
    p.add_argument("--ppo-envs", type=int, default=8, help="SB3 slots for PPO (default %(default)s)")
    p.add_argument("--noise-std", type=float, default=1.0,
                   help="pixel noise of our envs, >= 0 (exercises sensing; default %(default)s)")
    p.add_argument("--dropout", type=float, default=0.05,
                   help="marker dropout of our envs, in [0, 1) (default %(default)s)")
    p.add_argument("--threads", default=None, metavar="K1,K2,...",
                   help="VFL_ENV_THREADS counts at which to time the formation kernel (--formation size, a "
                        "subprocess each), ratios against the fewest, or '' for none (default: 1,2 where "
                        "numba may use 2 threads)")
    p.add_argument("--evaluate", default="default", metavar="{default,one-seed,none}",
                   help="the main job to time: 'default' (vfl evaluate with its defaults), 'one-seed' "
                        "(--seeds 1 --noise 0) or 'none' (default %(default)s)")
    p.add_argument("--evaluate-repeats", type=int, default=3,
                   help="repeats of the main job per worker count, >= 1 (the median is reported; "
                        "default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed of every env and action bank (default 0)")
    p.add_argument("--json", metavar="PATH", help="write the results as JSON")
    p.add_argument("--plot", metavar="PATH", help="write the cost-per-agent-step plot (a .png)")
    p.add_argument("--table", metavar="PATH", help="also write the markdown table to this file")
    p.add_argument("--against", metavar="PATH",
                   help="the JSON of an earlier vfl bench run: the table says how much the peers timed in "
                        "both runs changed (run-to-run variation of the machine)")
    p.add_argument("--no-progress", "--no-progress-bar", dest="no_progress", action="store_true",
                   help="no progress bar")


def _fail(msg: str):
    raise SystemExit(f"vfl bench: error: {msg}")


def _ints(text: str, flag: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        _fail(f"{flag} must be comma-separated integers >= 1, got {text!r}")
    if not values or any(v < 1 for v in values):
        _fail(f"{flag} must be comma-separated integers >= 1, got {text!r}")
    return values


def _size(text: str, flag: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        b, n = (int(v) for v in parts)
    except ValueError:
        _fail(f"{flag} sizes must look like BxN (e.g. 1024x5) with B, N >= 1, got {text!r}")
    if b < 1 or n < 1:
        _fail(f"{flag} sizes must look like BxN (e.g. 1024x5) with B, N >= 1, got {text!r}")
    return b, n


def _writable(path: str | None, flag: str, suffix: str | None = None) -> None:
    if path is None:
        return
    from agents.common.paths import check_output_file

    if suffix and Path(path).suffix.lower() != suffix:
        _fail(f"{flag} must end in {suffix}, got {path!r}")
    try:
        check_output_file(flag, path)
    except ValueError as exc:
        _fail(str(exc))


def _env_limit(name: str, default: int) -> int | float:
    """A bound of this command: ``default``, or the environment variable ``name`` (a number > 0)."""
    from agents.common.limits import env_limit

    try:
        return env_limit(name, default)
    except ValueError as exc:
        _fail(str(exc))


def check(args) -> dict:
    """Validate every argument before any work; returns the keywords of ``run_bench``."""
    from agents.tools.bench import PEERS

    if not args.seconds > 0 or args.seconds != args.seconds or args.seconds == float("inf"):
        _fail(f"--seconds must be a finite number > 0, got {args.seconds}")
    limit = _env_limit("VFL_BENCH_MAX_SECONDS", 600)
    if args.seconds > limit:
        _fail(f"--seconds must be at most {limit} s per timed run (every case runs --repeats times; the "
              f"environment variable VFL_BENCH_MAX_SECONDS lifts the limit), got {args.seconds:g}")
    if args.repeats < 3:
        _fail(f"--repeats must be >= 3 (the median of interleaved repeats is reported), got {args.repeats}")
    if args.repeats > 100:
        _fail(f"--repeats must be at most 100 (the median of 100 repeats is as steady as it gets), got "
              f"{args.repeats}")
    for flag, value in (("--peer-batch", args.peer_batch), ("--n-followers", args.n_followers),
                        ("--ppo-envs", args.ppo_envs)):
        if value < 1:
            _fail(f"{flag} must be >= 1, got {value}")
    if args.ppo_steps < 0:
        _fail(f"--ppo-steps must be >= 0 (0 skips PPO), got {args.ppo_steps}")
    if args.ppo_steps and args.ppo_steps < 2 * args.ppo_envs:
        _fail(f"--ppo-steps must be 0 or >= 2 * --ppo-envs = {2 * args.ppo_envs}, got {args.ppo_steps}")
    if not 0 <= args.noise_std < float("inf"):
        _fail(f"--noise-std must be a finite number >= 0, got {args.noise_std}")
    if not 0 <= args.dropout < 1:
        _fail(f"--dropout must be in [0, 1), got {args.dropout}")
    peers = [p.strip() for p in args.peers.split(",") if p.strip()]
    unknown = sorted(set(peers) - set(PEERS))
    if unknown:
        _fail(f"--peers must be a comma-separated subset of {', '.join(PEERS)}, got unknown {unknown}")
    _writable(args.json, "--json")
    _writable(args.plot, "--plot", ".png")
    _writable(args.table, "--table")
    from agents.common.paths import check_distinct

    try:
        check_distinct({"--json": args.json, "--plot": args.plot, "--table": args.table})
    except ValueError as exc:
        _fail(str(exc))
    earlier = _earlier(args.against)
    if args.evaluate not in ("default", "one-seed", "none"):
        _fail(f"--evaluate must be one of default, one-seed, none, got {args.evaluate!r}")
    if args.evaluate_repeats < 1:
        _fail(f"--evaluate-repeats must be >= 1, got {args.evaluate_repeats}")
    return {"threads": _threads(args.threads),
            "evaluate": None if args.evaluate == "none" else args.evaluate,
            "evaluate_repeats": args.evaluate_repeats, "against": earlier, "seconds": args.seconds,
            "repeats": args.repeats, "ppo_steps": args.ppo_steps,
            "ppo_envs": args.ppo_envs, "vector_batches": _ints(args.vector_batches, "--vector-batches"),
            "peer_batch": args.peer_batch, "formation": _size(args.formation, "--formation"),
            "sweep": [_size(s, "--sweep") for s in args.sweep.split(",") if s.strip()],
            "n_followers": args.n_followers, "peers": peers, "noise_std": args.noise_std,
            "dropout": args.dropout, "seed": args.seed}


def _threads(text: str | None) -> list[int]:
    """The ``--threads`` counts, each in 1..numba's NUMBA_NUM_THREADS, at least two (a ratio needs
    two); None: 1 and 2 where numba may use two threads, else none."""
    from agents.tools.bench import max_threads

    limit = max_threads()
    if text is None:
        return [1, 2] if limit >= 2 else []
    if not text.strip():
        return []
    try:
        values = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        values = []
    if len(values) < 2 or values[0] < 1 or values[-1] > limit:
        _fail(f"--threads must be '' or at least two comma-separated integers in 1..{limit} (numba's "
              f"NUMBA_NUM_THREADS), got {text!r}")
    return values


def _earlier(path: str | None) -> dict | None:
    """The results of an earlier run (``--against``), read and checked before any work."""
    if path is None:
        return None
    import json

    try:
        earlier = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        _fail(f"--against must be the JSON of a vfl bench run (--json), got {path!r} ({exc})")
    if not (isinstance(earlier, dict) and isinstance(earlier.get("rows"), list) and "machine" in earlier):
        _fail(f"--against must be the JSON of a vfl bench run (--json), got {path!r} "
              "(no 'rows' and 'machine')")
    return earlier


def run(args) -> int:
    options = check(args)
    earlier = options.pop("against")
    from agents.common.paths import write_json, write_text
    from agents.tools.bench import run_bench
    from agents.tools.bench_report import against, markdown, plot

    data = run_bench(progress=not args.no_progress, **options)
    if earlier is not None:
        data["against"] = against(data, earlier, args.against)
    table = markdown(data)
    print(table, end="")
    for w in data["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    if args.json:
        write_json(args.json, data)
    if args.table:
        write_text(args.table, table)
    if args.plot:
        plot(data, args.plot)
    return 0
