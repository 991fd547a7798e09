"""The ``vfl`` command line: ``vfl <command> --help`` for each command."""

from __future__ import annotations

import argparse
import importlib
import sys

#: subcommand name -> module under agents.cli (each has add_parser and run)
COMMANDS: dict[str, str] = {
    "bench": "bench",
    "render": "render",
    "reproduce": "reproduce",
    "train": "train",
    "evaluate": "evaluate",
    "tune": "tune",
    # tools
    "soak": "soak",
    "readme": "readme",
    "profile": "profile",
    "baselines-report": "baselines_report",
    "rllib-throughput": "rllib_throughput",
    "architecture": "architecture",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vfl", description="vfl-env: vision-based follow-the-leader environments and benchmarks."
    )
    sub = parser.add_subparsers(dest="command", metavar="command", required=True)
    for module in COMMANDS.values():
        importlib.import_module(f"agents.cli.{module}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    module = importlib.import_module(f"agents.cli.{COMMANDS[args.command]}")
    return int(module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
