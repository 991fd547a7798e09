"""What produced a result file: the ``provenance`` block of every ``--json`` the ``vfl`` commands write.

:func:`collect` gives a JSON-ready dict::

    {"vfl_env": "0.3.0", "commit": "211f163...", "dirty": False,     # commit: a git checkout only
     "python": "3.11.2", "packages": {"numpy": "2.4.0", ...},        # the installed ones of PACKAGES
     "policies": [{"name": "pretrained", "spec": "pretrained",
                   "files": [{"path": ".../model.zip", "sha256": "..."}, ...]}, ...],
     "command": "vfl evaluate --seeds 1", "date": "2026-12-21T04:20:00+00:00",
     "machine": {"platform": "Linux-...", "machine": "x86_64", "cpu_count": 2, "cpus_usable": 2},
     "env": {"VFL_ENV_JIT": None, "VFL_ENV_THREADS": None}}

A policy's files are what its spec reads: ``pretrained`` and ``sb3:PATH`` the model zip and
``vecnormalize.pkl`` (and ``train_args.json`` of a run folder), ``observer-tuned`` / ``fl-tuned``
their settings JSON, ``rllib:PATH`` every file of the checkpoint folder, ``file.py:make`` the file,
``module:make`` the module's file; the paper's controllers at their defaults read none.

>>> sha256_file(__file__) == sha256_file(__file__)
True
>>> policy_files("observer")
[]
>>> [Path(f).name for f in spec_paths("fl-tuned")]
['fl-tuned.json']
"""

from __future__ import annotations

import datetime
import hashlib
import os
import platform
import re
import shlex
import subprocess
import sys
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

from agents.common.shipped import PRETRAINED_DIR, shipped_dir

__all__ = ["PACKAGES", "collect", "code_version", "git_commit", "package_versions", "policy_files",
           "sha256_file", "spec_paths", "split_label"]

#: the distributions whose versions a result depends on (those installed are recorded)
PACKAGES = ("numpy", "scipy", "numba", "gymnasium", "pettingzoo", "torch", "stable-baselines3",
            "rliable", "ray")

#: the repository (or site-packages) folder holding vfl_env, baselines and agents
_ROOT = Path(__file__).resolve().parents[2]
#: the shipped files (agents/pretrained)


def sha256_file(path: str | Path) -> str:
    """The hex sha256 of the file at ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def code_version() -> str:
    """vfl-env's version: the installed distribution's, else ``vfl_env.__version__``."""
    try:
        return metadata.version("vfl-env")
    except metadata.PackageNotFoundError:
        import vfl_env

        return vfl_env.__version__


def git_commit(root: str | Path = _ROOT) -> tuple[str | None, bool | None]:
    """``(commit, dirty)`` of the git checkout the code runs from (``root`` holds ``.git``; an installed
    wheel has none: ``(None, None)``).  ``dirty``: tracked files differ from the commit."""
    root = Path(root)
    if not (root / ".git").exists():
        return None, None
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return None, None
    return commit or None, bool(status.strip())


def package_versions(names: Iterable[str] = PACKAGES) -> dict[str, str]:
    """``{distribution: version}`` of those of ``names`` that are installed."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def split_label(text: str) -> tuple[str, str]:
    """``(label, spec)`` of ``NAME=SPEC`` (``(spec, spec)`` without a name), as the policy specs read.

    >>> split_label("mine=./my_follower.py:make"), split_label("sb3:runs/a=b")
    (('mine', './my_follower.py:make'), ('sb3:runs/a=b', 'sb3:runs/a=b'))
    """
    text = text.strip()
    name, sep, spec = text.partition("=")
    if sep and re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*", name) and spec.strip():
        return name, spec.strip()
    return text, text


def _sb3_paths(path: Path) -> list[Path]:
    if path.is_dir():
        zips = [path / "model.zip"] if (path / "model.zip").is_file() else sorted(path.glob("*.zip"))
        extra = [path / n for n in ("vecnormalize.pkl", "train_args.json") if (path / n).is_file()]
        return zips + extra
    if not path.is_file() and path.with_suffix(".zip").is_file():
        path = path.with_suffix(".zip")
    if not path.is_file():
        return []
    norms = [path.with_name(f"{path.stem}_vecnormalize.pkl"), path.with_name("vecnormalize.pkl")]
    return [path] + [n for n in norms if n.is_file()][:1]


def _module_file(module: str) -> Path | None:
    loaded = sys.modules.get(module)
    if loaded is not None and getattr(loaded, "__file__", None):
        return Path(loaded.__file__)
    local = Path.cwd() / (module.replace(".", "/") + ".py")
    if local.is_file():
        return local
    try:
        import importlib.util

        found = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    return Path(found.origin) if found is not None and found.origin not in (None, "built-in") else None


def spec_paths(spec: str) -> list[Path]:
    """The files policy ``spec`` (without a ``NAME=``) reads (see the module docstring)."""
    if shipped_dir(spec) is not None:
        return _sb3_paths(shipped_dir(spec))
    if spec in ("observer-tuned", "fl-tuned"):
        return [PRETRAINED_DIR / f"{spec}.json"]
    if spec in ("observer-comp", "fl-comp"):
        return [PRETRAINED_DIR / f"{spec}-tuned.json"]
    if spec.startswith("sb3:"):
        return _sb3_paths(Path(spec[4:]).expanduser())
    if spec.startswith("rllib:"):
        root = Path(spec[6:]).expanduser()
        return sorted(p for p in root.rglob("*") if p.is_file()) if root.is_dir() else []
    source, sep, attr = spec.rpartition(":")
    if not (sep and source and attr):
        return []  # a built-in controller at its defaults
    if source.endswith(".py") or "/" in source or "\\" in source:
        path = Path(source).expanduser()
        return [path] if path.is_file() else []
    found = _module_file(source)
    return [found] if found is not None and found.is_file() else []


def policy_files(spec: str) -> list[dict[str, str]]:
    """``[{"path": ..., "sha256": ...}]`` of the files policy ``spec`` reads (paths as given, resolved
    for the shipped ones)."""
    return [{"path": str(p), "sha256": sha256_file(p)} for p in spec_paths(spec) if p.is_file()]


def _policies(policies: Iterable[Any]) -> list[dict[str, Any]]:
    out = []
    for item in policies:
        if isinstance(item, str):
            name, spec = split_label(item)
            out.append({"name": name, "spec": spec, "files": policy_files(spec)})
        elif (isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str)
              and isinstance(item[1], str)):  # a member of a set of runs: (label, spec)
            out.append({"name": item[0], "spec": item[1], "files": policy_files(item[1])})
        elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
            out.append({"name": item[0], "spec": None, "object": type(item[1]).__name__, "files": []})
        else:
            out.append({"name": getattr(item, "__name__", type(item).__name__), "spec": None, "files": []})
    return out


def _usable_cpus() -> int | None:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count()


def collect(policies: Iterable[Any] = (), argv: list[str] | None = None) -> dict[str, Any]:
    """The provenance block (module docstring) for a run of ``policies`` (specs, optionally
    ``NAME=SPEC``, or ``(name, spec)`` pairs as for a set of runs; a ``(name, policy)`` pair or a
    factory is recorded by name only), started by the
    command line ``argv`` (default ``sys.argv``, its program shown by its file name)."""
    argv = list(sys.argv if argv is None else argv)
    if argv:
        argv[0] = Path(argv[0]).name
    commit, dirty = git_commit()
    return {
        "vfl_env": code_version(),
        "commit": commit,
        "dirty": dirty,
        "python": platform.python_version(),
        "packages": package_versions(),
        "policies": _policies(policies),
        "command": shlex.join(argv),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"platform": platform.platform(), "machine": platform.machine(),
                    "cpu_count": os.cpu_count(), "cpus_usable": _usable_cpus()},
        "env": {k: os.environ.get(k) for k in ("VFL_ENV_JIT", "VFL_ENV_THREADS")},
    }
