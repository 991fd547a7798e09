"""Output paths of the ``vfl`` commands: checked before any work starts, written by one rule.

The rule, for every output of every command (``--json``, ``--csv``, ``--out``, ...):

- a **new path or a regular file** is written atomically: into a hidden temporary file in the same
  folder (``.NAME.vfltmpPID_XXXXXXXX.SUFFIX``, same suffix, so that writers that pick the format from
  it, such as matplotlib, still do), moved onto the path with ``os.replace`` only when the write
  finished.  A reader never sees a half-written file and an interrupted write leaves the old file.
  Temporary files of the same target left by a process that no longer runs (a SIGKILL during the
  write) are removed by the next write of that target.
- a **symlink is followed**: its target is written by this rule (the link stays a link).
- a **character device or a FIFO** (``/dev/null``, ``/dev/tty``, a named pipe) is written through in
  place, never replaced: the content is made in a temporary file first and then streamed into it (a
  FIFO blocks until a reader opens it).  ``/dev/stdout``, ``/dev/stderr`` and ``/dev/fd/N`` write
  into this process's own stream, after what it printed so far.
- a **folder, socket or block device** is refused (``ValueError``).

:func:`check_output_file` and :func:`check_output_dir` refuse, with a one-line ``ValueError`` naming the
flag and the path, a path whose parent is a file, a folder where a file is expected (or a file where a
folder is), a socket or block device, a folder that cannot be written (tried by creating, and removing,
a temporary file there and any missing folders on the way, so ``/proc/x`` fails before the run), and
(for run directories) an existing non-empty folder unless overwriting was asked for.
:func:`check_distinct` refuses two outputs (or an output and an input) of one run naming one file.
:func:`atomic_path` yields the temporary path and applies the rule; :func:`write_text`,
:func:`write_json` (by the one rule of :mod:`agents.common.jsonable`) and :func:`save_figure` use it.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from agents.common.jsonable import jsonable
from agents.common.lock import LOCK_NAME

__all__ = ["check_output_file", "check_output_dir", "check_distinct", "atomic_path", "write_text",
           "write_json", "save_figure", "output_target", "TEMP_TAG"]

#: the mark of this module's temporary files: ``.NAME`` + ``.vfltmp`` + ``PID_XXXXXXXX`` + suffix
TEMP_TAG = "vfltmp"

_FD_LINK = re.compile(r"/(?:proc/(self|thread-self|\d+)|dev)/fd/(\d+)")
_STD = {"/dev/stdin": 0, "/dev/stdout": 1, "/dev/stderr": 2}


def _own_fd(path: Path) -> int | None:
    """The file descriptor of this process that ``path`` names (``/dev/stdout``, ``/dev/fd/1``,
    ``/proc/self/fd/1`` or a symlink to one of them), else None."""
    p = os.path.abspath(os.path.expanduser(str(path)))
    for _ in range(40):  # the kernel's own limit on symlink hops
        if p in _STD and not os.path.islink(p):
            return _STD[p]
        m = _FD_LINK.fullmatch(p)
        if m and (m.group(1) in (None, "self", "thread-self") or int(m.group(1)) == os.getpid()):
            return int(m.group(2))
        if not os.path.islink(p):
            return None
        p = os.path.normpath(os.path.join(os.path.dirname(p), os.readlink(p)))
    return None


def output_target(flag: str, path: str | Path) -> tuple[str, Path | int]:
    """How the rule of this module writes ``path``: ``("file", target)`` (atomic replace of ``target``:
    ``path`` or, for a symlink, the file it points to, existing or not), ``("stream", target)`` (a
    character device or FIFO, written through in place) or ``("fd", n)`` (this process's own file
    descriptor ``n``).  ``ValueError`` naming ``flag`` for a folder, a socket or a block device."""
    path = Path(os.path.expanduser(str(path)))
    fd = _own_fd(path)
    if fd is not None:
        try:
            os.fstat(fd)
        except OSError as exc:
            raise ValueError(f"{flag} {str(path)!r} names file descriptor {fd}, which is not open "
                             f"({exc.strerror})") from None
        return "fd", fd
    target = Path(os.path.realpath(path))
    try:
        mode = os.stat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):  # a new path (a parent that is a file: refused later)
        return "file", target
    except OSError as exc:
        raise ValueError(f"{flag} {str(path)!r} cannot be looked at ({exc.strerror})") from None
    if stat.S_ISREG(mode):
        return "file", target
    if stat.S_ISDIR(mode):
        raise ValueError(f"{flag} {str(path)!r} is a folder; give a file path")
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return "stream", target
    what = "a socket" if stat.S_ISSOCK(mode) else "a block device" if stat.S_ISBLK(mode) else "not a file"
    raise ValueError(f"{flag} {str(path)!r} is {what}: refused (outputs are regular files, new paths, "
                     "FIFOs or character devices such as /dev/null)")


def _writable_parent(flag: str, path: Path, shown: Path | None = None) -> None:
    """The nearest existing ancestor of ``path`` must be a writable folder (it will be created below);
    the error names ``shown`` (the path as given, e.g. the symlink whose target ``path`` is)."""
    shown = path if shown is None else shown
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{flag} {str(shown)!r}: {str(parent)!r} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {str(shown)!r}: folder {str(parent)!r} is not writable")


def _temp_name(target: Path) -> str:
    return f".{target.name}.{TEMP_TAG}{os.getpid()}_"


def _probe(flag: str, shown: Path, folder: Path) -> None:
    """Create ``folder`` (and its missing parents) and a temporary file in it, then remove all of that
    again: ``ValueError`` naming ``flag`` if any step fails (``/proc/x``, a read-only mount, ...)."""
    made = []
    try:
        missing = []
        f = folder
        while not f.exists() and f != f.parent:
            missing.append(f)
            f = f.parent
        for d in reversed(missing):
            d.mkdir()
            made.append(d)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{TEMP_TAG}{os.getpid()}_probe_")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        where = exc.filename if exc.filename else folder
        raise ValueError(f"{flag} {str(shown)!r}: cannot write there ({exc.strerror}: "
                         f"{str(where)!r})") from None
    finally:
        for d in reversed(made):
            with contextlib.suppress(OSError):
                d.rmdir()


def check_output_file(flag: str, path: str | Path | None) -> Path | None:
    """``path`` as a ``Path`` if a file can be written there by the rule of this module (``None`` passes
    through); else ``ValueError`` naming ``flag`` and the path."""
    if path is None:
        return None
    path = Path(path)
    if str(path) in ("", "."):
        raise ValueError(f"{flag} must be a file path, got {str(path)!r}")
    kind, target = output_target(flag, path)
    if kind == "fd":
        return path
    if kind == "stream":
        if not os.access(target, os.W_OK):
            raise ValueError(f"{flag} {str(path)!r} exists and is not writable")
        return path
    if target.exists() and not os.access(target, os.W_OK):
        raise ValueError(f"{flag} {str(path)!r} exists and is not writable")
    _writable_parent(flag, target, path)
    _probe(flag, path, target.parent)
    return path


def check_output_dir(flag: str, path: str | Path, overwrite: bool = True,
                     overwrite_flag: str = "--overwrite") -> Path:
    """``path`` as a ``Path`` if it can be a run folder (tried by writing a temporary file in it); with
    ``overwrite=False`` it must not exist or be empty (a folder holding only the lock of
    :mod:`agents.common.lock` is empty; the error names ``flag``, the path and ``overwrite_flag``)."""
    path = Path(path)
    if str(path) == "":
        raise ValueError(f"{flag} must be a folder path, got ''")
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a file; give a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ValueError(f"{flag} {str(path)!r} is not writable")
        if not overwrite and any(p.name != LOCK_NAME for p in path.iterdir()):  # a lock alone is empty
            raise ValueError(f"{flag} {str(path)!r} exists and is not empty; pass {overwrite_flag} to "
                             f"write over it, or choose another {flag}")
        _probe(flag, path, path)
        return path
    _writable_parent(flag, path)
    _probe(flag, path, path)
    return path


def _same_key(path: str | Path) -> Path:
    """What two paths share when they name one file: the resolved path (symlinks followed)."""
    return Path(os.path.realpath(os.path.expanduser(str(path))))


def check_distinct(outputs: dict[str, str | Path | None], inputs: dict[str, str | Path | None] | None = None
                   ) -> None:
    """Refuse two output flags of one command that name the same path (``{flag: path}``; None is
    skipped; symlinks followed): the second write would replace the first, or a file would take a
    folder's place; and an output that names one of ``inputs`` (``{what: path}``), which the run
    still reads.  Devices and streams (``/dev/null``, ``/dev/stdout``) may be named more than once.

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
        key = _same_key(path)
        with contextlib.suppress(ValueError):  # the per-flag checks refuse what cannot be written
            if output_target(flag, path)[0] != "file":
                continue
        if key in seen:
            raise ValueError(f"{seen[key]} and {flag} name the same path {str(path)!r}; give each its own")
        seen[key] = flag
    for what, path in (inputs or {}).items():
        if path is not None and _same_key(path) in seen:
            raise ValueError(f"{seen[_same_key(path)]} {str(path)!r} is {what}, which this run reads; "
                             "give the output another path")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def _remove_stale(target: Path) -> None:
    """Remove the temporary files of ``target`` that a process no longer running left behind."""
    pattern = re.compile(re.escape(f".{target.name}.{TEMP_TAG}") + r"(\d+)_\w+"
                         + re.escape(target.suffix or ".tmp"))
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            m = pattern.fullmatch(entry.name)
            if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)


def _stream_into(tmp: str, kind: str, target: Path | int) -> None:
    """Copy the finished temporary file into a device or FIFO (opened for writing, never truncated or
    replaced) or into this process's own file descriptor."""
    with open(tmp, "rb") as src:
        if kind == "fd":
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            while chunk := src.read(1 << 20):
                view = memoryview(chunk)
                while view:
                    view = view[os.write(int(target), view):]
            return
        with open(target, "wb", buffering=0) as dst:
            while chunk := src.read(1 << 20):
                dst.write(chunk)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path for the content of ``path`` (same suffix); when the block finished, apply
    the rule of this module: ``os.replace`` it onto ``path`` (or a symlink's target), or stream it into
    a device, FIFO or own stream.  An exception in the block leaves ``path`` as it was."""
    path = Path(path)
    kind, target = output_target(str(path), path)
    suffix = path.suffix or ".tmp"
    if kind != "file":
        fd, tmp = tempfile.mkstemp(prefix=f".{TEMP_TAG}{os.getpid()}_", suffix=suffix)
        os.close(fd)
        try:
            yield Path(tmp)
            _stream_into(tmp, kind, target)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(target)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=_temp_name(target), suffix=target.suffix or ".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a normal file is readable by the group too
    try:
        yield Path(tmp)
        try:  # the target may have changed since the check: never replace anything but a regular file
            mode = os.lstat(target).st_mode
        except FileNotFoundError:
            mode = None
        if mode is not None and not stat.S_ISREG(mode):
            raise ValueError(f"{str(path)!r} became a {'folder' if stat.S_ISDIR(mode) else 'special file'} "
                             "while it was written; not replaced")
        os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` by the rule of this module; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(text)
    return path


def write_json(path: str | Path, data: Any, *, indent: int = 1, sort_keys: bool = False) -> Path:
    """Write ``jsonable(data)`` (:mod:`agents.common.jsonable`: NaN and inf as null, numpy as Python) to
    ``path`` by the rule of this module, as strict JSON with a final newline; returns the path."""
    text = json.dumps(jsonable(data), indent=indent, sort_keys=sort_keys, allow_nan=False)
    return write_text(path, text + "\n")


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` by the rule of this module (the format from the suffix unless
    ``format=`` is given)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or "png")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return path
