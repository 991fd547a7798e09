"""The ``vfl`` command line: ``vfl <command> --help`` for each command.

A refused input or a failing user's policy or maneuver ends a command with one line naming it; with
the environment variable ``VFL_DEBUG=1`` the traceback of the exception behind that line is printed
first (to stderr).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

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
    try:
        return int(module.run(args) or 0)
    except SystemExit as exc:
        if os.environ.get("VFL_DEBUG", "") not in ("", "0") and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__, file=sys.stderr)
        raise


if __name__ == "__main__":
    sys.exit(main())
