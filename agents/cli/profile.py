"""``vfl profile``: per-step cost of the env kinds against peer envs, and a cProfile summary of their
step loops (:mod:`agents.tools.profile_step`); the numbers in docs/bench/PROFILE.md.

    vfl profile                 # us per step, then the profiles
    vfl profile --no-profile --kernel --scaling --warmup
    vfl profile --vector-ratio  # VectorEnv B=1024 / CartPole only
    vfl profile --gap           # the reality gap's cost, kernel step 1024 x 5, on / off
"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("profile", help="per-step cost of the env kinds, and cProfile summaries",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--no-profile", action="store_true", help="only the per-step costs, no cProfile")
    p.add_argument("--kernel", action="store_true", help="World.step alone at B=1024")
    p.add_argument("--scaling", action="store_true", help="reset/step cost against N")
    p.add_argument("--warmup", action="store_true", help="JIT warm-up, cold and cached")
    p.add_argument("--vector-ratio", action="store_true",
                   help="only VectorEnv B=1024 against CartPole-v1's vector env, interleaved")
    p.add_argument("--gap", action="store_true",
                   help="only the kernel step with every reality-gap option on / off, 1024 x 5")
    p.add_argument("--threads", action="store_true",
                   help="only the kernel step with VFL_ENV_THREADS=1 against 2, 1024 x 5")


def run(args) -> int:
    from agents.tools.profile_step import run_profile

    run_profile(no_profile=args.no_profile, with_kernel=args.kernel, with_scaling=args.scaling,
                with_warmup=args.warmup, only_vector_ratio=args.vector_ratio, only_gap=args.gap,
                only_threads=args.threads)
    return 0
