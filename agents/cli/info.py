"""``vfl info``: what is installed and where: versions, the shipped files, the JIT cache, threads.

Prints vfl-env's version (and the git commit when it runs from a checkout), Python and the versions
of the packages it uses (with the extra that installs a missing one), the folders of the shipped
files (the learned follower, the tuned baselines' settings, the hyperparameter files, the examples),
whether the step kernel is compiled (numba; ``VFL_ENV_JIT=0`` turns it off) and how much of it is
cached on disk (a cold cache compiles on the first env step), and ``VFL_ENV_THREADS``.  ``--json``
gives the same as JSON on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

#: the distributions ``vfl info`` lists, with the extra that installs each (None: a core dependency)
PACKAGES: dict[str, str | None] = {
    "numpy": None, "scipy": None, "numba": None, "gymnasium": None, "pettingzoo": None,
    "matplotlib": None, "pygame": None, "stable-baselines3": "train", "torch": "train",
    "pyyaml": "train", "imageio": "render", "rliable": "stats", "ray": "rllib",
}

_AGENTS = Path(__file__).resolve().parents[1]
#: the shipped files, by what they are
SHIPPED: dict[str, Path] = {
    "pretrained": _AGENTS / "pretrained",
    "hyperparams": _AGENTS / "hyperparams",
    "examples": _AGENTS / "examples",
}


def add_parser(sub) -> None:
    p = sub.add_parser("info", help="versions, where the shipped files live, JIT cache, threads",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", action="store_true", help="print it as JSON")


def _jit() -> dict[str, Any]:
    """The step kernel's compilation: on or off, numba's version, the cache folder and its entries."""
    from vfl_env.sim import jit

    out: dict[str, Any] = {"enabled": jit.ENABLED, "VFL_ENV_JIT": os.environ.get("VFL_ENV_JIT"),
                           "cache_dir": None, "cached": 0, "kernels": 0,
                           "step_cached": False}
    if not jit.ENABLED:
        return out
    from vfl_env.sim import kernel

    dispatchers = {n: v for n, v in vars(kernel).items() if hasattr(v, "_cache") and hasattr(v, "py_func")}
    cached, dirs = [], set()
    for name, d in dispatchers.items():
        try:  # numba's own record of where it caches this function
            folder, prefix = Path(d._cache._cache_path), d._cache._impl.filename_base
        except AttributeError:
            continue
        dirs.add(str(folder))
        if any(folder.glob(f"{prefix}*.nbi")):
            cached.append(name)
    out.update(cache_dir=sorted(dirs)[0] if len(dirs) == 1 else (sorted(dirs) or None), cached=len(cached),
               kernels=len(dispatchers), step_cached="step" in cached)
    return out


def collect() -> dict[str, Any]:
    """Everything ``vfl info`` prints, as a dict."""
    from importlib import metadata

    from agents.common.provenance import code_version, git_commit

    commit, dirty = git_commit()
    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    from vfl_env.sim import jit

    return {
        "vfl_env": code_version(),
        "commit": commit,
        "dirty": dirty,
        "python": f"{platform.python_version()} ({sys.executable})",
        "packages": packages,
        "package_dir": str(_AGENTS.parent),
        "shipped": {k: str(v) for k, v in SHIPPED.items()},
        "jit": _jit(),
        "threads": {"VFL_ENV_THREADS": os.environ.get("VFL_ENV_THREADS"), "kernel_threads": jit.THREADS,
                    "cpus": os.cpu_count()},
    }


def text(info: dict[str, Any]) -> str:
    """The human form of :func:`collect`."""
    from agents.cli.extras import install_hint

    commit = info["commit"]
    lines = [f"vfl-env {info['vfl_env']}"
             + (f" (git {commit[:12]}{', modified' if info['dirty'] else ''})" if commit else " (installed)"),
             f"python  {info['python']}", "", "packages:"]
    width = max(map(len, info["packages"]))
    for name, version in info["packages"].items():
        extra = PACKAGES[name]
        shown = version or ("not installed" + (f": {install_hint(extra)}" if extra else " (a dependency!)"))
        lines.append(f"  {name:<{width}}  {shown}")
    lines += ["", f"installed at {info['package_dir']}", "shipped files:"]
    for name, folder in info["shipped"].items():
        found = sorted(p.name for p in Path(folder).iterdir() if p.is_file()) if Path(folder).is_dir() else []
        lines.append(f"  {name:<11}  {folder}" + (f"  ({', '.join(found)})" if found else "  (missing)"))
    jit = info["jit"]
    lines.append("")
    if jit["enabled"]:
        state = ("warm: the step kernel is compiled" if jit["step_cached"] else
                 "cold: the first env step compiles the kernel (once), then it is cached")
        lines.append(f"JIT      numba on; cache {jit['cache_dir']} ({jit['cached']} of {jit['kernels']} "
                     f"functions cached): {state}")
    else:
        why = "VFL_ENV_JIT=0" if jit["VFL_ENV_JIT"] is not None else "numba not installed"
        lines.append(f"JIT      off ({why}): the kernel runs as plain Python")
    threads = info["threads"]
    lines.append(f"threads  VFL_ENV_THREADS={threads['VFL_ENV_THREADS'] or 'unset'}: the kernel runs on "
                 f"{threads['kernel_threads']} of {threads['cpus']} cpus")
    return "\n".join(lines) + "\n"


def run(args) -> int:
    info = collect()
    sys.stdout.write(json.dumps(info, indent=1) + "\n" if args.json else text(info))
    return 0
