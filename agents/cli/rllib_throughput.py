"""``vfl rllib-throughput``: throughput of the RLlib backend (env steps/s), the numbers in docs/rllib.md
(:mod:`agents.tools.rllib_throughput`).

``vfl rllib-throughput env``: follower steps/s of the two multi-agent envs stepped through the
``MultiAgentEnv`` API with random actions, no Ray.  ``vfl rllib-throughput ppo --env-runners 0 1 2``:
whole PPO iterations of ``vfl train --backend rllib`` per env-runner count (needs the ``rllib``
extra); ``--address`` joins a cluster.  Medians over ``--repeats``, the first iteration of each run
dropped.
"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("rllib-throughput", help="throughput of the RLlib backend (env steps/s)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    what = p.add_subparsers(dest="what", metavar="what", required=True)
    e = what.add_parser("env", help="the envs alone, no Ray")
    e.add_argument("--copies", type=int, nargs="+", default=[8])
    e.add_argument("--steps", type=int, default=3000)
    e.add_argument("--repeats", type=int, default=5)
    q = what.add_parser("ppo", help="whole PPO iterations per env-runner count")
    q.add_argument("--env-runners", type=int, nargs="+", default=[0, 1, 2])
    q.add_argument("--envs-per-runner", type=int, default=1)
    q.add_argument("--rllib-env", choices=("pettingzoo", "vector"), default="pettingzoo")
    q.add_argument("--copies", type=int, default=8)
    q.add_argument("--iterations", type=int, default=4)
    q.add_argument("--repeats", type=int, default=3)
    q.add_argument("--address", default=None)
    for s in (e, q):
        s.add_argument("--json", metavar="PATH", help="also write the results as JSON")


def run(args) -> int:
    from agents.common.paths import write_json
    from agents.tools.rllib_throughput import env_table, ppo_table

    if args.what == "env":
        out = env_table(args.copies, args.steps, args.repeats)
    else:
        out = ppo_table(args.env_runners, args.envs_per_runner, args.rllib_env, args.copies,
                        args.iterations, args.repeats, args.address)
    if args.json:
        write_json(args.json, out)
    return 0
