"""Generated sections of markdown files: the text between ``<!-- begin: NAME -->`` and
``<!-- end: NAME -->`` is replaced by a command's output, so numbers in docs are never typed.

``vfl evaluate --readme PATH --readme-section NAME`` writes its tables this way; any other command can
pipe its markdown in:

    vfl readme docs/benchmark/README.md bench < table.md

>>> text = "a\\n<!-- begin: t -->\\nold\\n<!-- end: t -->\\nb\\n"
>>> replace_section(text, "t", "new\\n")
'a\\n<!-- begin: t -->\\nnew\\n<!-- end: t -->\\nb\\n'
"""

from __future__ import annotations

import re
from pathlib import Path

from agents.common.paths import write_text

__all__ = ["replace_section", "write_section"]

_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


def _markers(name: str) -> tuple[str, str]:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"section name must be letters, digits, '_', '.' or '-', got {name!r}")
    return f"<!-- begin: {name} -->", f"<!-- end: {name} -->"


def replace_section(text: str, name: str, body: str) -> str:
    """``text`` with the lines between the ``name`` markers replaced by ``body``; ``ValueError``
    unless each marker occurs exactly once, begin before end."""
    begin, end = _markers(name)
    if text.count(begin) != 1 or text.count(end) != 1:
        raise ValueError(f"section {name!r} needs exactly one {begin!r} and one {end!r}; found "
                         f"{text.count(begin)} and {text.count(end)}")
    a = text.index(begin) + len(begin)
    b = text.index(end)
    if b < a:
        raise ValueError(f"section {name!r}: {end!r} comes before {begin!r}")
    body = body if body.endswith("\n") else body + "\n"
    return text[:a] + "\n" + body + text[b:]


def write_section(path: str | Path, name: str, body: str) -> None:
    """Replace section ``name`` of the file ``path`` by ``body`` (written atomically); an empty body
    (a command that failed before printing, piped in) is refused, the section left as it was."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no file {str(path)!r} to write section {name!r} into")
    if not body.strip():
        raise ValueError(f"the body for section {name!r} of {str(path)!r} is empty (did the command "
                         "piped in fail?); the section is left as it was")
    write_text(path, replace_section(path.read_text(), name, body))
