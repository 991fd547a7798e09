"""``vfl example``: copy a shipped example (a hand-written follower) into a folder of yours.

The examples live in the installed package (``vfl info`` prints where); in a clone, ``examples/``
links to them.  Then, from that folder::

    vfl example --out mine && cd mine
    vfl evaluate --policies mine=./my_follower.py:make observer-tuned fl-tuned --out plots
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: the shipped examples (package data of ``agents``)
EXAMPLES_DIR = Path(__file__).parents[1] / "examples"


def examples() -> dict[str, Path]:
    """``{name: file}`` of the shipped examples (name: the file's stem)."""
    return {p.stem: p for p in sorted(EXAMPLES_DIR.glob("*.py")) if not p.name.startswith("_")}


def add_parser(sub) -> None:
    names = list(examples())
    p = sub.add_parser("example", help="copy a shipped example follower into a folder of yours",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", nargs="?", default=names[0] if names else None, choices=names,
                   help="which example (default %(default)s)")
    p.add_argument("--out", metavar="DIR", default=".", help="folder to write it into (default: here)")
    p.add_argument("--overwrite", action="store_true", help="replace a file of that name already there")


def run(args) -> int:
    from agents.common.paths import check_output_file, write_text

    source = examples()[args.name]
    target = Path(args.out) / source.name
    if target.is_symlink() or (target.exists() and not target.is_file()):
        raise SystemExit(f"vfl example: {str(target)!r} is not a regular file; it is left alone")
    if target.exists() and not args.overwrite:
        raise SystemExit(f"vfl example: {str(target)!r} exists; give --overwrite to replace it")
    try:
        check_output_file("--out", target)
    except ValueError as exc:
        raise SystemExit(f"vfl example: {exc}") from exc
    write_text(target, source.read_text())
    print(f"wrote {target}", file=sys.stderr)
    return 0
