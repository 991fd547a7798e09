"""``vfl architecture``: draw the package-level import graph of vfl-env from the code
(:mod:`agents.tools.architecture`), the picture of docs/architecture.md, and print its edges.

    vfl architecture                              # writes docs/architecture.png
    vfl architecture --out /tmp/architecture.png
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("architecture", help="draw the package-level import graph (docs/architecture.png)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("docs/architecture.png"),
                   help="PNG to write (default: %(default)s)")


def run(args) -> int:
    from agents.common.paths import check_output_file
    from agents.tools.architecture import draw, module_imports, package_graph

    try:
        check_output_file("--out", args.out)
    except ValueError as exc:
        raise SystemExit(f"vfl architecture: {exc}") from exc
    graph = package_graph(module_imports())
    for (a, b), count in sorted(graph.edges.items()):
        print(f"{a} -> {b}: {count} import{'s' if count > 1 else ''}")
    print(f"wrote {draw(graph, args.out)}")
    return 0
