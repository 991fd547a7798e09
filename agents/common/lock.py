"""One writer per folder: a lock a second command on the same folder is refused by, while the first runs.

:func:`folder_lock` holds an exclusive ``flock`` on ``FOLDER/.vfl.lock`` for the length of a ``with``
block, and removes the file at its end.  The operating system releases the lock when the holder exits,
however it exits: a killed command leaves the file behind, but no lock (the next command takes it over,
and :func:`agents.common.paths.check_output_dir` counts a folder holding only that file as empty).  The
file keeps the holder's PID, named in the refusal.  ``flock`` locks
are per open file, so a second ``with folder_lock(...)`` on one folder is refused inside one process
too.  Where ``fcntl`` is missing (Windows) there is no lock and :func:`folder_lock` says so once, as a
``UserWarning``.

>>> import tempfile
>>> with tempfile.TemporaryDirectory() as d, folder_lock("--out", d):
...     try:
...         with folder_lock("--out", d):
...             pass
...     except ValueError as e:
...         print(str(e).split(" is in use")[0] == f"--out {d!r}")
True
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterator
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = ["LOCK_NAME", "folder_lock"]

#: the lock file inside a locked folder
LOCK_NAME = ".vfl.lock"


@contextlib.contextmanager
def folder_lock(flag: str, folder: str | Path, what: str = "another command") -> Iterator[None]:
    """Hold ``folder``'s lock for the block; ``ValueError`` naming ``flag``, the folder and the holder's
    PID when ``what`` holds it already.  ``folder`` must exist."""
    if fcntl is None:  # pragma: no cover - Windows
        warnings.warn(f"{flag} {str(folder)!r}: no folder lock on this platform (no fcntl); two commands "
                      "on one folder at once are not refused", UserWarning, stacklevel=3)
        yield
        return
    path = Path(folder) / LOCK_NAME
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise ValueError(f"{flag} {str(folder)!r} is in use by {what} (PID {holder}); wait for it to "
                             "finish, or choose another folder") from None
        try:  # the file locked is still the one at `path` (a holder that ended may have removed it)
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            path.unlink()  # before the lock goes, so that a waiting command re-opens a new file
        os.close(fd)
