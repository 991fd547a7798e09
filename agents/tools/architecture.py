"""The project's package-level import graph, read from the code and drawn: ``vfl architecture``
writes ``docs/architecture.png`` (the picture of ``docs/architecture.md``).

:func:`module_imports` parses every module of ``vfl_env``, ``baselines`` and ``agents`` with
:mod:`ast` and lists the project modules each one imports (an import inside a function counts too,
as it does for import-linter, which enforces the same layers in ``make lint``).  :func:`package_graph`
folds modules into boxes (:func:`box_of`: ``agents.<job>``, ``baselines``, ``vfl_env.<part>`` and
``vfl_env`` for its public surface; the thin re-exports at ``agents``' old flat paths are left out)
with their file and line counts and the number of import statements between two boxes.
:func:`draw` puts each box in the row of its depth (the longest import chain below it), so every
arrow points down.

>>> graph = package_graph(module_imports())
>>> ("agents.cli", "agents.benchmark") in graph.edges, ("vfl_env.sim", "agents.common") in graph.edges
(True, False)
>>> graph.depth()["vfl_env.sim"], graph.depth()["agents.cli"] > graph.depth()["agents.benchmark"]
(0, True)
"""

from __future__ import annotations

import ast
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["PACKAGES", "ROOT", "module_imports", "box_of", "Graph", "package_graph", "draw"]

#: the project's packages, top layer first
PACKAGES = ("agents", "baselines", "vfl_env")
#: the folder holding them (the repository)
ROOT = Path(__file__).resolve().parents[2]
#: box colours by package
_COLOURS = {"agents": "#dbe9f6", "baselines": "#fde7c8", "vfl_env": "#dcefd9"}


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The absolute names an import statement of ``module`` names (relative imports resolved)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    if not node.level:
        return [node.module or ""]
    base = module.split(".")
    base = base[:len(base) - node.level + (1 if is_package else 0)]
    return [".".join(base + ([node.module] if node.module else []))]


def module_imports(root: str | Path = ROOT) -> dict[str, tuple[Path, list[str]]]:
    """Every module of :data:`PACKAGES` under ``root`` -> ``(its file, the project modules it
    imports, once per import statement)``; ``from package import name`` counts as the package's."""
    root = Path(root)
    out: dict[str, tuple[Path, list[str]]] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            name = _module_name(path, root)
            tree = ast.parse(path.read_text(), filename=str(path))
            names = [n for node in ast.walk(tree) for n in _imported(node, name, path.name == "__init__.py")]
            out[name] = (path, [n for n in names if n.split(".")[0] in PACKAGES])
    return out


def box_of(module: str) -> str | None:
    """The box ``module`` is drawn in; None for the thin re-exports at ``agents``' old flat paths
    (``agents.evaluate``, ``agents.rllib.env``, ...) and ``agents`` itself.

    >>> box_of("agents.training.rllib.env"), box_of("vfl_env.formation_v1"), box_of("agents.train")
    ('agents.training', 'vfl_env', None)
    """
    parts = module.split(".")
    if parts[0] == "baselines":
        return "baselines"
    if parts[0] == "vfl_env":
        inner = len(parts) > 1 and parts[1] in ("envs", "render", "sim")
        return f"vfl_env.{parts[1]}" if inner else "vfl_env"
    if len(parts) > 1 and (ROOT / "agents" / parts[1]).is_dir() and parts[1] != "rllib":
        return f"agents.{parts[1]}"
    return None


@dataclass
class Graph:
    """Boxes with ``(files, lines)`` and ``(importer box, imported box) -> import statements``."""

    sizes: dict[str, tuple[int, int]] = field(default_factory=dict)
    edges: Counter = field(default_factory=Counter)

    def depth(self) -> dict[str, int]:
        """Each box's row: 0 for a box that imports none, else one more than the deepest it imports."""
        memo: dict[str, int] = {}

        def rank(box: str, seen: tuple[str, ...] = ()) -> int:
            if box in seen:
                raise ValueError(f"import cycle between boxes: {' -> '.join(seen + (box,))}")
            if box not in memo:
                below = [b for (a, b) in self.edges if a == box]
                memo[box] = 1 + max((rank(b, seen + (box,)) for b in below), default=-1)
            return memo[box]

        return {box: rank(box) for box in self.sizes}


def package_graph(imports: dict[str, tuple[Path, list[str]]]) -> Graph:
    """Fold :func:`module_imports` into boxes (:func:`box_of`); an import of ``vfl_env.sim.x`` from a
    module of ``vfl_env.envs`` is an edge ``vfl_env.envs -> vfl_env.sim``."""
    graph = Graph()
    files: Counter = Counter()
    lines: Counter = Counter()
    for module, (path, names) in imports.items():
        box = box_of(module)
        if box is None:
            continue
        files[box] += 1
        lines[box] += path.read_text().count("\n")
        for name in names:
            target = box_of(name)
            if target is not None and target != box:
                graph.edges[(box, target)] += 1
    graph.sizes = {box: (files[box], lines[box]) for box in files}
    return graph


def _positions(graph: Graph) -> dict[str, tuple[float, float]]:
    """Box centres: a column per package (``agents``, ``baselines``, ``vfl_env``, left to right, as
    they import each other), and inside one the rows of :meth:`Graph.depth` over its own imports
    (top: the part nothing else there imports), spread over the same height."""
    inner = Graph(graph.sizes, Counter({(a, b): n for (a, b), n in graph.edges.items()
                                        if a.split(".")[0] == b.split(".")[0]}))
    depth = inner.depth()
    height = max(depth.values())
    pos: dict[str, tuple[float, float]] = {}
    left = 0.0
    for package in PACKAGES:
        boxes = sorted(b for b in graph.sizes if b.split(".")[0] == package)
        rows: dict[int, list[str]] = {}
        for box in boxes:
            rows.setdefault(depth[box], []).append(box)
        top = max(rows)
        width = max(len(r) for r in rows.values())
        for d, row in rows.items():
            y = height / 2 if top == 0 else d * height / top
            for i, box in enumerate(row):
                pos[box] = (left + (i + 0.5) * width / len(row), y)
        left += width + 0.35
    return pos


def draw(graph: Graph, path: str | Path) -> Path:
    """The picture of ``graph``: a box per package part (name, files, lines), an arrow per pair of
    boxes that import each other (dark inside a package, light across), its width by the number of
    import statements; saved atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Patch

    from agents.common.paths import save_figure

    pos = _positions(graph)
    right = max(x for x, _ in pos.values()) + 0.5
    top = max(y for _, y in pos.values())
    fig, ax = plt.subplots(figsize=(2.0 * right + 0.4, 1.05 * top + 2.0))
    bw, bh = 0.88, 0.46
    for (a, b), count in sorted(graph.edges.items()):
        (xa, ya), (xb, yb) = pos[a], pos[b]
        same = a.split(".")[0] == b.split(".")[0]
        start = (xa, ya - bh / 2) if same or abs(xb - xa) < bw else (xa + bw / 2, ya)
        end = (xb, yb + bh / 2) if same else (xb - bw / 2, yb)
        ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=9,
                                     lw=0.5 + 0.2 * min(count, 12), color="0.2" if same else "#4a78a8",
                                     alpha=0.75 if same else 0.35, connectionstyle="arc3,rad=0.06",
                                     shrinkA=1, shrinkB=1, zorder=1))
    for box, (x, y) in pos.items():
        ax.add_patch(FancyBboxPatch((x - bw / 2, y - bh / 2), bw, bh, boxstyle="round,pad=0.02",
                                    fc=_COLOURS[box.split(".")[0]], ec="0.25", lw=1.0, zorder=2))
        files, lines = graph.sizes[box]
        ax.text(x, y + 0.07, box, ha="center", va="center", fontsize=9, weight="bold", zorder=3)
        ax.text(x, y - 0.12, f"{files} files, {lines:,} lines", ha="center", va="center", fontsize=7.5,
                color="0.25", zorder=3)
    ax.set_xlim(-0.05, right)
    ax.set_ylim(-0.5, top + 0.5)
    ax.axis("off")
    ax.legend(handles=[Patch(fc=c, ec="0.25", label=p) for p, c in _COLOURS.items()], loc="upper center",
              bbox_to_anchor=(0.5, 0.0), ncol=3, frameon=False, fontsize=8)
    ax.set_title("Imports between the parts of vfl-env: arrow from importer to imported, width by the "
                 "number of import statements\n(dark: inside a package, light: across packages; "
                 "generated from the code by `vfl architecture`)", fontsize=9)
    fig.tight_layout()
    try:
        return save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
