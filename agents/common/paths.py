"""Output paths of the ``vfl`` commands: checked before any work starts, written atomically.

:func:`check_output_file` and :func:`check_output_dir` refuse, with a one-line ``ValueError`` naming the
flag and the path, a path whose parent is a file, a folder where a file is expected (or a file where a
folder is), a folder that cannot be written, and (for run directories) an existing non-empty folder
unless overwriting was asked for.  :func:`atomic_path` yields a temporary path in the target's folder
(same suffix, so that writers that pick the format from it, such as matplotlib, still do) and moves it
into place with ``os.replace`` only when the block finished; :func:`write_text`, :func:`write_json` (by
the one rule of :mod:`agents.common.jsonable`) and :func:`save_figure` use it.  A reader never sees a
half-written file, and an interrupted write leaves the old file.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from agents.common.jsonable import jsonable

__all__ = ["check_output_file", "check_output_dir", "check_distinct", "atomic_path", "write_text",
           "write_json", "save_figure"]


def _writable_parent(flag: str, path: Path) -> None:
    """The nearest existing ancestor of ``path`` must be a writable folder (it will be created below)."""
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {str(path)!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {str(path)!r}: folder {str(parent)!r} is not writable")


def check_output_file(flag: str, path: str | Path | None) -> Path | None:
    """``path`` as a ``Path`` if a file can be written there (``None`` passes through); else ``ValueError``
    naming ``flag`` and the path."""
    if path is None:
        return None
    path = Path(path)
    if str(path) in ("", "."):
        raise ValueError(f"{flag} must be a file path, got {str(path)!r}")
    if path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a folder; give a file path")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{flag} {str(path)!r} exists and is not writable")
    _writable_parent(flag, path)
    return path


def check_output_dir(flag: str, path: str | Path, overwrite: bool = True,
                     overwrite_flag: str = "--overwrite") -> Path:
    """``path`` as a ``Path`` if it can be a run folder; with ``overwrite=False`` it must not exist or be
    empty (the error names ``flag``, the path and ``overwrite_flag``)."""
    path = Path(path)
    if str(path) == "":
        raise ValueError(f"{flag} must be a folder path, got ''")
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a file; give a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ValueError(f"{flag} {str(path)!r} is not writable")
        if not overwrite and any(path.iterdir()):
            raise ValueError(f"{flag} {str(path)!r} exists and is not empty; pass {overwrite_flag} to "
                             f"write over it, or choose another {flag}")
        return path
    _writable_parent(flag, path)
    return path


def check_distinct(outputs: dict[str, str | Path | None]) -> None:
    """Refuse two output flags of one command that name the same path (``{flag: path}``; None is
    skipped): the second write would replace the first, or a file would take a folder's place.

    >>> check_distinct({"--csv": "a.csv", "--json": "a.json", "--out": None})
    >>> check_distinct({"--out": "plots", "--json": "plots"})
    Traceback (most recent call last):
    ...
    ValueError: --out and --json name the same path 'plots'; give each its own
    """
    seen: dict[Path, str] = {}
    for flag, path in outputs.items():
        if path is None:
            continue
        key = Path(os.path.abspath(os.path.expanduser(str(path))))
        if key in seen:
            raise ValueError(f"{seen[key]} and {flag} name the same path {str(path)!r}; give each its own")
        seen[key] = flag


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` (same suffix); on success ``os.replace`` it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix or ".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a normal file is readable by the group too
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(text)
    return path


def write_json(path: str | Path, data: Any, *, indent: int = 1, sort_keys: bool = False) -> Path:
    """Write ``jsonable(data)`` (:mod:`agents.common.jsonable`: NaN and inf as null, numpy as Python) to
    ``path`` atomically as strict JSON with a final newline; returns the path."""
    text = json.dumps(jsonable(data), indent=indent, sort_keys=sort_keys, allow_nan=False)
    return write_text(path, text + "\n")


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format from the suffix unless ``format=`` is given)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or "png")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return path
