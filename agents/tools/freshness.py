"""Is a generated doc older than the code it describes?  A sha256 of each ``make docs-*`` target's
inputs, stored with the docs when the target writes them, compared with the inputs now.

Each target of :data:`TARGETS` lists what it writes (``docs``) and, explicitly, its inputs: the modules
that compute its numbers and the data files it reads (globs, relative to the repository), and for
``docs-architecture`` the import graph itself.  ``make docs-X`` ends with
``python -m agents.tools.freshness stamp docs-X``, which records the inputs' hashes in
:data:`MANIFEST`; ``python -m agents.tools.freshness`` (and ``tests/agents/tools/test_freshness.py``,
so ``make test`` and CI) fails when any input has changed since, naming the doc, the inputs that changed
and the ``make`` command that regenerates it.

The inputs are narrow on purpose: the modules that compute a doc's numbers, not the whole repository,
so that an unrelated commit does not trip the check.  Not listed: the envs and the simulator (their
streams are pinned bit for bit by the tests of ``tests/sim`` and ``tests/envs``), the output and
provenance helpers (``agents.common.paths``, ``provenance``, ...), and the machine (``docs-bench``'s
timings are re-measured by judgement when the hot path, ``vfl_env/sim/kernel.py``, or the bench code
changes: those two are its inputs).  A Python file is hashed by its tokens without comments and
docstrings (:func:`fingerprint`), so an edit of only those does not make a doc stale; any other file
by its bytes.  ``docs-architecture``'s picture is stale when a box or an arrow of the import graph
appears or goes, not when a file count, a line count or an arrow's width (import statements) moves.

    python -m agents.tools.freshness                    # exit 1 naming the stale docs
    python -m agents.tools.freshness stamp docs-bench   # what `make docs-bench` runs at its end
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import sys
import tokenize
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["MANIFEST", "TARGETS", "Target", "fingerprint", "input_hashes", "stamp", "check", "main"]

#: where the hashes live, relative to the repository
MANIFEST = Path("docs/freshness.json")
ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Target:
    """One ``make`` target: the docs it writes, its inputs (globs), an input computed from the code
    (``derived(root) -> text``), and the targets to run after it (which read what it writes)."""

    docs: tuple[str, ...]
    inputs: tuple[str, ...]
    derived: Callable[[Path], str] | None = None
    then: tuple[str, ...] = ()


def _import_graph(root: Path) -> str:
    """docs/architecture.png's content that the code decides: its boxes and arrows (not their sizes)."""
    from agents.tools.architecture import module_imports, package_graph

    graph = package_graph(module_imports(root))
    return "\n".join(sorted(graph.sizes) + [f"{a} -> {b}" for a, b in sorted(graph.edges)])


#: the policies every benchmark scores: how they are built and loaded, and the shipped files
_POLICIES = ("baselines/*.py", "agents/policies/registry.py", "agents/policies/specs.py",
             "agents/policies/sb3.py", "agents/common/shipped.py", "agents/policies/tuned.py",
             "agents/policies/features.py", "agents/policies/history.py", "agents/policies/saved.py",
             "agents/policies/inputs.py",
             "agents/pretrained/model.zip", "agents/pretrained/vecnormalize.pkl",
             "agents/pretrained/train_args.json", "agents/pretrained/observer-tuned.json",
             "agents/pretrained/fl-tuned.json")
#: vfl evaluate: the harness, its metrics, tables, figures and held-out split, the rollout, the flags
_EVALUATE = ("agents/cli/evaluate.py", "agents/benchmark/harness.py", "agents/benchmark/metrics.py",
             "agents/benchmark/results.py", "agents/benchmark/distribution.py", "agents/benchmark/plots.py",
             "agents/common/rollout.py", "agents/common/paper.py", "agents/common/end_reason.py") + _POLICIES
#: sets of training runs (NAME=sb3:GLOB): expanded, and scored with rliable
_RUNSETS = ("agents/policies/runsets.py", "agents/benchmark/stats.py")

#: the run sets of docs/learning/runs/seeds that make docs-seeds scores (the Makefile's SEED_SETS, and
#: ppo-dr; a test checks that these are exactly the runs its recipe names): a run added for another doc
#: does not stale it
_SEED_SETS = ("ppo", "ppo-lin2m", "ppo-search", "ppo-search3", "sac", "td3", "td3-search3", "ppo_lstm",
              "ppo_lstm-search3", "ppo-form", "ppo-dr")

_README = ("then `make docs-readme` (the README's headline table and docs/bench/README.md's tables are "
           "copied from it)",)

TARGETS: dict[str, Target] = {
    "docs-reproduce": Target(
        docs=("docs/reproduce/",),
        inputs=("agents/cli/reproduce.py", "agents/paper/reproduce.py", "agents/paper/sec5.py",
                "agents/paper/sec5_plots.py", "agents/paper/sec5_report.py", "agents/paper/claims/*.py",
                "agents/benchmark/metrics.py", "agents/common/rollout.py", "agents/common/paper.py")
        + _POLICIES),
    "docs-evaluate": Target(
        docs=("docs/benchmark/ (results, tables, figures, chain3, chain5, offdist)",
              "agents/pretrained/MODEL_CARD.md (its generated section)"),
        inputs=_EVALUATE + ("agents/pretrained/formation/*",),  # its chains score pretrained-formation
        then=_README),
    "docs-robustness": Target(
        docs=("docs/benchmark/robustness/",),
        inputs=_EVALUATE + _RUNSETS + ("agents/benchmark/sweep.py", "agents/pretrained/*-comp-tuned.json",
                                       "agents/pretrained/ppo_lstm/*",
                                       "docs/learning/runs/seeds/ppo-dr-seed*/**/*",
                                       "docs/learning/runs/seeds/ppo_lstm-dr-seed*/**/*")),
    "docs-seeds": Target(
        docs=("docs/learning/seeds/",
              "docs/learning/README.md, in-distribution.md and chains.md (their generated sections)",
              "docs/learning/search.md (its rescore section)",
              "agents/pretrained/MODEL_CARD.md (its shipped table)"),
        inputs=_EVALUATE + _RUNSETS
        + tuple(f"docs/learning/runs/seeds/{name}-seed*/**/*" for name in _SEED_SETS)
        + ("docs/learning/search/ppo/rescore/**/*",  # the rescore table
           "agents/tools/ship.py", "agents/pretrained/*/SHIPPED.json")),
    "docs-search": Target(
        docs=("docs/learning/search.md (its search_* sections)",),
        inputs=("docs/learning/search/*/trials.csv", "docs/learning/search/*/search.json",
                "agents/training/search.py", "agents/cli/search.py", "agents/tools/readme.py",
                "agents/cli/readme.py")),
    "docs-bench": Target(
        docs=("docs/bench/ (results, tables, the cost plot)",),
        inputs=("agents/cli/bench.py", "agents/tools/bench.py", "agents/tools/bench_cases.py",
                "agents/tools/bench_report.py", "vfl_env/sim/kernel.py"),
        then=_README),
    "docs-readme": Target(
        docs=("README.md (its headline table)", "docs/bench/README.md (its tables)"),
        inputs=("agents/tools/readme.py", "agents/cli/readme.py", "docs/benchmark/table.md",
                "docs/bench/table.md", "docs/bench/table-noise-free.md")),
    "docs-architecture": Target(
        docs=("docs/architecture.png",),
        inputs=("agents/tools/architecture.py",),
        derived=_import_graph),
}

_SKIP = {tokenize.COMMENT, tokenize.NL, tokenize.ENCODING, tokenize.ENDMARKER}
_FSTRING_START = getattr(tokenize, "FSTRING_START", None)  # Python >= 3.12 splits f-strings
_FSTRING_END = getattr(tokenize, "FSTRING_END", None)


def _tokens(source: str) -> list[tuple[int, str]]:
    """``source``'s tokens as ``(type, text)``, an f-string one STRING token on every Python."""
    lines = source.splitlines(keepends=True)
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))

    def offset(pos: tuple[int, int]) -> int:
        return starts[pos[0] - 1] + pos[1]

    out: list[tuple[int, str]] = []
    depth, begin = 0, None
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if _FSTRING_START is not None and tok.type == _FSTRING_START:
            depth += 1
            begin = tok.start if depth == 1 else begin
            continue
        if depth:
            if tok.type == _FSTRING_END:
                depth -= 1
                if not depth:
                    out.append((tokenize.STRING, source[offset(begin):offset(tok.end)]))
            continue
        if tok.type not in _SKIP:
            out.append((tok.type, tok.string))
    return out


def fingerprint(path: str | Path) -> str:
    """sha256 of a file: a ``.py`` file's tokens without comments, blank lines and string statements
    (docstrings: they do nothing), any other file's bytes.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "a.py").write_text('def f():\\n    "Doc."\\n    return 1  # one\\n')
    >>> _ = (d / "b.py").write_text('def f():\\n    "Another doc."\\n\\n    return 1\\n')
    >>> _ = (d / "c.py").write_text('def f():\\n    return 2\\n')
    >>> fingerprint(d / "a.py") == fingerprint(d / "b.py"), fingerprint(d / "a.py") == fingerprint(d / "c.py")
    (True, False)
    """
    path = Path(path)
    data = path.read_bytes()
    if path.suffix != ".py":
        return hashlib.sha256(data).hexdigest()
    kept: list[str] = []
    toks = _tokens(data.decode("utf-8"))
    structural = {tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT}
    for i, (kind, text) in enumerate(toks):
        at_statement_start = i == 0 or toks[i - 1][0] in structural
        ends_statement = i + 1 == len(toks) or toks[i + 1][0] == tokenize.NEWLINE
        if kind == tokenize.STRING and at_statement_start and ends_statement:
            continue  # a string statement: a docstring
        if kind == tokenize.NEWLINE:
            text = "\n"
            if kept and kept[-1] in ("\n", "<indent>", "<dedent>"):
                continue
        elif kind == tokenize.INDENT:
            text = "<indent>"
        elif kind == tokenize.DEDENT:
            text = "<dedent>"
        kept.append(text)
    return hashlib.sha256("\x00".join(kept).encode()).hexdigest()


def _files(root: Path, pattern: str) -> list[Path]:
    return sorted(p for p in root.glob(pattern) if p.is_file() and "__pycache__" not in p.parts)


def input_hashes(name: str, root: str | Path = ROOT) -> dict[str, str]:
    """``{input file (relative): sha256}`` of target ``name`` now (and ``<derived>`` for a computed
    input); ``ValueError`` for an unknown target."""
    if name not in TARGETS:
        raise ValueError(f"target must be one of {sorted(TARGETS)}, got {name!r}")
    root = Path(root)
    target = TARGETS[name]
    hashes = {p.relative_to(root).as_posix(): fingerprint(p) for pattern in target.inputs
              for p in _files(root, pattern)}
    if target.derived is not None:
        hashes["<derived>"] = hashlib.sha256(target.derived(root).encode()).hexdigest()
    return dict(sorted(hashes.items()))


def _digest(hashes: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(hashes, sort_keys=True).encode()).hexdigest()


def _load(root: Path) -> dict:
    path = root / MANIFEST
    return json.loads(path.read_text()) if path.is_file() else {}


def stamp(names: list[str], root: str | Path = ROOT) -> Path:
    """Record the inputs of the targets ``names`` as they are now (the other targets' entries stay);
    a pattern that matches no file is a ``ValueError`` (a typo would hash nothing)."""
    from agents.common.paths import write_text

    root = Path(root)
    manifest = _load(root)
    for name in names:
        hashes = input_hashes(name, root)  # names the allowed targets for an unknown one
        empty = [p for p in TARGETS[name].inputs if not _files(root, p)]
        if empty:
            raise ValueError(f"{name}: input pattern(s) {empty} match no file under {root}")
        manifest[name] = {"make": f"make {name}", "docs": list(TARGETS[name].docs),
                          "sha256": _digest(hashes), "inputs": hashes}
    manifest = dict(sorted(manifest.items()))
    return write_text(root / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def check(root: str | Path = ROOT) -> list[str]:
    """One message per target whose docs are older than their inputs (or were never stamped)."""
    root = Path(root)
    manifest = _load(root)
    messages = []
    for name, target in TARGETS.items():
        docs = ", ".join(target.docs)
        then = "".join(f", {t}" for t in target.then)
        entry = manifest.get(name)
        if entry is None:
            messages.append(f"{docs}: no hash of its inputs in {MANIFEST}; run `make {name}`{then}")
            continue
        now = input_hashes(name, root)
        if _digest(now) == entry.get("sha256"):
            continue
        old = entry.get("inputs", {})
        changed = [k for k in now if k in old and now[k] != old[k]]
        added = [k for k in now if k not in old]
        removed = [k for k in old if k not in now]
        what = "; ".join(f"{label} {', '.join(files)}" for label, files in
                         (("changed", changed), ("new", added), ("gone", removed)) if files)
        messages.append(f"{docs} is older than the code it describes ({what or 'inputs differ'}): "
                        f"re-run `make {name}`{then}")
    return messages


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.tools.freshness", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    sub.add_parser("check", help="exit 1 naming the generated docs older than their inputs (the default)")
    p = sub.add_parser("stamp", help="record the inputs of TARGET(s) as they are now (the make targets "
                                     "run it after writing their docs)")
    p.add_argument("targets", nargs="+", metavar="TARGET", help=f"one of {', '.join(TARGETS)}")
    args = parser.parse_args(argv)
    if args.command == "stamp":
        try:
            path = stamp(args.targets)
        except ValueError as exc:
            print(f"freshness: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {path} ({', '.join(args.targets)})")
        return 0
    messages = check()
    for message in messages:
        print(message, file=sys.stderr)
    return 1 if messages else 0


if __name__ == "__main__":
    raise SystemExit(main())
