"""No generated doc is older than the code it describes (agents.tools.freshness, docs/freshness.json)."""

import re
from pathlib import Path

import pytest

from agents.tools import freshness

ROOT = Path(__file__).resolve().parents[3]
#: docs targets whose output a test compares with what the code gives now (no hash needed)
CHECKED_BY_OWN_TEST = {"docs-envs"}  # tests/agents/tools/test_env_pages.py


def test_generated_docs_are_not_older_than_the_code_they_describe():
    messages = freshness.check(ROOT)
    assert not messages, "\n".join(messages)


def _recipes(makefile: str) -> dict[str, list[str]]:
    recipes, name = {}, None
    for line in makefile.splitlines():
        m = re.match(r"^([A-Za-z0-9_-]+):", line)
        if m:
            name = m.group(1)
            recipes[name] = []
        elif line.startswith("\t") and name:
            recipes[name].append(line.strip())
        elif line.strip() and not line.startswith("#"):
            name = None
    return recipes


def test_every_target_of_make_docs_is_listed_and_stamps_its_inputs_last():
    makefile = (ROOT / "Makefile").read_text()
    docs = set(re.search(r"^docs: (.*)$", makefile, re.M).group(1).split()) - CHECKED_BY_OWN_TEST
    assert docs == set(freshness.TARGETS), "agents/tools/freshness.py TARGETS must list make docs' targets"
    recipes = _recipes(makefile)
    for name in docs:
        assert recipes[name][-1] == f"$(BIN)/python -m agents.tools.freshness stamp {name}", name


def test_the_runs_a_docs_target_reads_are_its_inputs_and_no_other_runs_are():
    """The run folders a target's recipe names ($(SEED_SETS) expanded) are inputs of that target, so a
    re-trained run stales the docs that score it, and no other committed run is, so a run added for
    one doc does not stale another (docs-seeds once listed every run)."""
    makefile = (ROOT / "Makefile").read_text()
    variables = {m.group(1): m.group(2).replace("\\\n", " ")
                 for m in re.finditer(r"^([A-Za-z0-9_]+) *[:?+]?= *((?:.*\\\n)*.*)$", makefile, re.M)}
    recipes = _recipes(makefile)
    runs_root = "docs/learning/runs/seeds/"

    def files(pattern):
        return {str(p.relative_to(ROOT)) for p in ROOT.glob(pattern) if p.is_file()}

    for name, target in freshness.TARGETS.items():
        text = " ".join(recipes[name])
        for _ in range(3):
            text = re.sub(r"\$[({]([A-Za-z0-9_]+)[)}]", lambda m: variables.get(m.group(1), m.group(0)), text)
        assert "$(" not in text and "${" not in text, f"{name}: a Makefile variable the test cannot expand"
        runs = set(re.findall(runs_root.replace("/", r"/") + r"[^\s\"]+", text))
        read = set().union(*(files(run + "/**/*") for run in runs)) if runs else set()
        listed = set().union(*(files(p) for p in target.inputs if p.startswith(runs_root)))
        for run in runs:
            assert files(run + "/**/*"), f"{name}: {run} matches no committed run"
        assert read <= listed, f"{name} reads {sorted(read - listed)[:3]}..., not among its freshness inputs"
        assert listed <= read, f"{name} lists runs it never reads as inputs: {sorted(listed - read)[:3]}..."
    assert any(p.startswith(runs_root) for p in freshness.TARGETS["docs-seeds"].inputs)


@pytest.fixture(name="tree")
def tree_fixture(tmp_path, monkeypatch):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "numbers.py").write_text('"""Computes."""\n\n\ndef value():\n    return 1  # one\n')
    (tmp_path / "data.csv").write_text("a,b\n1,2\n")
    monkeypatch.setattr(freshness, "TARGETS", {
        "docs-x": freshness.Target(docs=("docs/x/",), inputs=("pkg/*.py", "data.csv"),
                                   then=("then `make docs-readme`",))})
    return tmp_path


def test_a_changed_input_names_the_doc_the_input_and_the_command(tree):
    assert freshness.check(tree) == [
        "docs/x/: no hash of its inputs in docs/freshness.json; run `make docs-x`, then `make docs-readme`"]
    freshness.stamp(["docs-x"], tree)
    assert freshness.check(tree) == []
    code = tree / "pkg" / "numbers.py"
    code.write_text('"""Computes the value."""\n\n\ndef value():\n    # the one\n    return 1\n')
    assert freshness.check(tree) == [], "a docstring or comment edit does not make a doc stale"
    code.write_text('"""Computes."""\n\n\ndef value():\n    return 2\n')
    (tree / "pkg" / "more.py").write_text("X = 1\n")
    (tree / "data.csv").unlink()
    [message] = freshness.check(tree)
    assert message == ("docs/x/ is older than the code it describes (changed pkg/numbers.py; "
                       "new pkg/more.py; gone data.csv): re-run `make docs-x`, then `make docs-readme`")


def test_stamp_refuses_an_unknown_target_and_a_pattern_that_matches_nothing(tree):
    with pytest.raises(ValueError, match=r"target must be one of \['docs-x'\], got 'docs-y'"):
        freshness.stamp(["docs-y"], tree)
    (tree / "data.csv").unlink()
    with pytest.raises(ValueError, match=r"docs-x: input pattern\(s\) \['data.csv'\] match no file"):
        freshness.stamp(["docs-x"], tree)


def test_the_fingerprint_sees_code_inside_f_strings_and_indentation(tmp_path):
    def fp(text):
        path = tmp_path / "m.py"
        path.write_text(text)
        return freshness.fingerprint(path)

    assert fp('x = f"{a:.3f}"\n') != fp('x = f"{a:.4f}"\n')
    assert fp("if a:\n    b()\n    c()\n") != fp("if a:\n    b()\nc()\n")
    assert fp('def f():\n    "Doc."\n    return 1\n') == fp("def f():\n    return 1\n")
    assert fp('def f():\n    x = "kept"\n') != fp("def f():\n    x = 'other'\n")
