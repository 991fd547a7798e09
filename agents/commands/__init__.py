"""One module per ``vfl`` subcommand, each with ``add_parser(subparsers)`` and ``run(args) -> int``."""
