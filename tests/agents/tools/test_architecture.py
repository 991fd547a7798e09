"""``vfl architecture``: the import graph read from the code, and its picture."""

import textwrap

import pytest

from agents.cli import main as vfl
from agents.tools.architecture import box_of, module_imports, package_graph


def _tree(root, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


def test_imports_count_every_statement_also_lazy_and_relative_ones(tmp_path):
    _tree(tmp_path, {
        "vfl_env/__init__.py": "from vfl_env.sim import world\n",
        "vfl_env/sim/__init__.py": "",
        "vfl_env/sim/world.py": "import numpy\nfrom . import kernel\n",
        "vfl_env/sim/kernel.py": "",
        "baselines/__init__.py": "",
        "agents/__init__.py": "",
        "agents/cli/__init__.py": """
            def run():
                from agents.benchmark import harness
                import vfl_env.sim
            """,
        "agents/benchmark/__init__.py": "",
        "agents/benchmark/harness.py": "from ..common import paths\n",
        "agents/common/__init__.py": "",
        "agents/common/paths.py": "",
    })
    imports = module_imports(tmp_path)
    assert imports["vfl_env.sim.world"][1] == ["vfl_env.sim"]  # from . import kernel; numpy is not ours
    assert imports["agents.cli"][1] == ["agents.benchmark", "vfl_env.sim"]  # inside a function too
    assert imports["agents.benchmark.harness"][1] == ["agents.common"]
    graph = package_graph(imports)
    assert dict(graph.edges) == {("vfl_env", "vfl_env.sim"): 1, ("agents.cli", "agents.benchmark"): 1,
                                 ("agents.cli", "vfl_env.sim"): 1, ("agents.benchmark", "agents.common"): 1}
    assert graph.sizes["vfl_env.sim"] == (3, 2)  # files, lines
    assert graph.depth() == {"vfl_env": 1, "vfl_env.sim": 0, "baselines": 0, "agents.cli": 2,
                             "agents.benchmark": 1, "agents.common": 0}


def test_a_cycle_between_boxes_is_named():
    from agents.tools.architecture import Graph

    graph = Graph({"agents.a": (1, 1), "agents.b": (1, 1)}, {("agents.a", "agents.b"): 1,
                                                            ("agents.b", "agents.a"): 2})
    with pytest.raises(ValueError, match="import cycle between boxes: agents.a -> agents.b -> agents.a"):
        graph.depth()


def test_old_flat_paths_are_left_out_and_the_project_has_its_layers():
    assert box_of("agents.evaluate") is None and box_of("agents.rllib.env") is None
    assert box_of("agents.paper.claims.lfs") == "agents.paper" and box_of("vfl_env") == "vfl_env"
    depth = package_graph(module_imports()).depth()
    assert depth["vfl_env.sim"] == 0 and depth["agents.cli"] == max(depth.values())
    assert depth["agents.cli"] > depth["agents.tools"] > depth["agents.training"] > depth["agents.benchmark"]


def test_vfl_architecture_writes_the_png_and_prints_the_edges(tmp_path, capsys):
    out = tmp_path / "docs" / "architecture.png"
    assert vfl(["architecture", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "agents.cli -> agents.benchmark: " in printed and f"wrote {out}" in printed
    with pytest.raises(SystemExit, match="vfl architecture: --out .* is a folder"):
        vfl(["architecture", "--out", str(tmp_path)])
