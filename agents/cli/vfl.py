"""The ``vfl`` command line: ``vfl <command> --help`` for each command.

A refused input or a failing user's policy or maneuver ends a command with one line naming it; with
the environment variable ``VFL_DEBUG=1`` the traceback of the exception behind that line is printed
first (to stderr), and so is the debug log of ``agents`` (e.g. how a saved follower was loaded: read
from its files, or through SB3 and why).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import traceback

from agents.cli.extras import message

#: subcommand name -> module under agents.cli (each has add_parser and run)
COMMANDS: dict[str, str] = {
    "bench": "bench",
    "render": "render",
    "reproduce": "reproduce",
    "train": "train",
    "evaluate": "evaluate",
    "tune": "tune",
    "search": "search",
    "example": "example",
    "info": "info",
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
    for name, module in COMMANDS.items():
        try:
            importlib.import_module(f"agents.cli.{module}").add_parser(sub)
        except ModuleNotFoundError as exc:  # an extra is missing: the command says which when run
            line = message(name, exc)
            if line is None:
                raise
            p = sub.add_parser(name, help=f"(not installed: {line.partition(': ')[2]})", add_help=False)
            p.set_defaults(missing_extra=line)
            continue
        _add_progress_flag(sub.choices[name])
    return parser


#: the dests of the commands' --no-progress flags
_NO_PROGRESS = ("no_progress_bar", "no_progress")


def _progress_dest(parser: argparse.ArgumentParser) -> str | None:
    return next((a.dest for a in parser._actions if a.dest in _NO_PROGRESS), None)


def _add_progress_flag(parser: argparse.ArgumentParser) -> None:
    """``--progress`` next to a command's ``--no-progress``: bars are drawn only when stderr is a
    terminal, unless forced (a log file gets none: a redrawn bar is a line per update there)."""
    if _progress_dest(parser) is not None:
        parser.add_argument("--progress", dest="force_progress", action="store_true",
                            help="progress bars even when stderr is not a terminal (default: only on one)")


def resolve_progress(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None,
                     stream=None) -> argparse.Namespace:
    """Set the command's ``--no-progress`` when ``stream`` (default stderr) is not a terminal and
    ``--progress`` was not given; both given is an error."""
    dest = next((d for d in _NO_PROGRESS if hasattr(args, d)), None)
    if dest is None:
        return args
    forced = getattr(args, "force_progress", False)
    if forced and getattr(args, dest):
        message = "--progress and --no-progress contradict each other; give one"
        if parser is not None:
            parser.error(message)
        raise ValueError(message)
    stream = sys.stderr if stream is None else stream
    if not forced and not (hasattr(stream, "isatty") and stream.isatty()):
        setattr(args, dest, True)
    return args


class _Stderr(logging.StreamHandler):
    """A handler writing to whatever ``sys.stderr`` is when it logs."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def _debug_log() -> tuple[logging.Handler, int] | None:
    """With ``VFL_DEBUG`` set, the ``agents`` loggers' debug messages go to stderr: ``(handler, the
    level before)`` for :func:`main` to undo when the command ends."""
    if os.environ.get("VFL_DEBUG", "") in ("", "0"):
        return None
    log = logging.getLogger("agents")
    handler, level = _Stderr(), log.level
    handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    return handler, level


def main(argv: list[str] | None = None) -> int:
    """``vfl COMMAND ...``; a module of an extra that is not installed ends the command with one line
    naming the extra (:mod:`agents.cli.extras`), not a traceback."""
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if getattr(args, "missing_extra", None):  # its flags are unknown here: only the extra matters
        raise SystemExit(args.missing_extra)
    if rest:  # what parse_args does
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    resolve_progress(args, parser)
    module = importlib.import_module(f"agents.cli.{COMMANDS[args.command]}")
    debug = _debug_log()
    try:
        return int(module.run(args) or 0)
    except SystemExit as exc:
        if os.environ.get("VFL_DEBUG", "") not in ("", "0") and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__, file=sys.stderr)
        raise
    except ModuleNotFoundError as exc:
        line = message(args.command, exc)
        if line is None:
            raise
        raise SystemExit(line) from exc
    finally:
        if debug is not None:
            logging.getLogger("agents").removeHandler(debug[0])
            logging.getLogger("agents").setLevel(debug[1])


if __name__ == "__main__":
    sys.exit(main())
