"""``vfl readme``: replace the text between ``<!-- begin: NAME -->`` and ``<!-- end: NAME -->`` of a
markdown file by a command's output, read from stdin or ``--from FILE`` (:mod:`agents.tools.readme`),
so numbers in docs are never typed in.

    vfl readme docs/benchmark/README.md bench < table.md
"""

from __future__ import annotations

import argparse


def add_parser(sub) -> None:
    p = sub.add_parser("readme", help="replace a generated section of a markdown file",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("path", help="markdown file holding the markers")
    p.add_argument("section", help="section name NAME of <!-- begin: NAME --> ... <!-- end: NAME -->")
    p.add_argument("--from", dest="source", metavar="FILE", help="read the body from FILE (default stdin)")


def run(args) -> int:
    import sys
    from pathlib import Path

    from agents.tools.readme import write_section

    body = Path(args.source).read_text() if args.source else sys.stdin.read()
    try:
        write_section(args.path, args.section, body)
    except ValueError as exc:
        raise SystemExit(f"vfl readme: {exc}") from exc
    return 0
