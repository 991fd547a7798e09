"""The ``vfl`` command line: :mod:`.vfl` builds the parser and dispatches; one module per subcommand
(``evaluate``, ``train``, ``tune``, ``render``, ``reproduce``, ``bench``, ``example``, ``info``, and the
tools ``soak``, ``readme``, ``profile``, ``baselines_report``, ``rllib_throughput``, ``architecture``),
each with ``add_parser(subparsers)`` and ``run(args) -> int``; ``options`` holds what several commands
share, ``extras`` the one-line message when an optional extra is missing."""

from agents.cli.vfl import COMMANDS, build_parser, main

__all__ = ["main", "build_parser", "COMMANDS"]
