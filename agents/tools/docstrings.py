"""The project's docstrings as Markdown, for the docs site (``make docs-site``) and the env pages.

The docstrings are written to read well in ``help()`` and in the code: reST inline literals
(````x````), Sphinx roles (``:class:`x```), reST simple tables (``====`` borders), doctest blocks
(``>>>``) and Markdown-style ``## Section`` headings.  :func:`rst_to_markdown` turns the first four
into Markdown (code spans, code spans, pipe tables, ``pycon`` fences); :func:`sections` splits a
docstring at its ``## `` headings.  The docs site applies :func:`rst_to_markdown` to every docstring it
renders (the griffe extension in ``docs/_hooks/griffe_rst.py``); :mod:`agents.tools.env_pages` to the
sections it copies into ``docs/envs/``.

>>> print(rst_to_markdown("Call :func:`vfl_env.make_config` with ``dt``::"))
Call `vfl_env.make_config` with `dt`:
>>> print(rst_to_markdown("==  ====\\ncode  name\\n==  ====\\n0   ``NONE``\\n==  ===="))
| code | name |
|---|---|
| 0 | `NONE` |
"""

from __future__ import annotations

import inspect
import re

__all__ = ["rst_to_markdown", "sections", "replace_tables", "table_cell"]

_ROLE = re.compile(r":(?:py:)?[a-z]+:`~?([^`<]*?)(?:\s*<([^`>]*)>)?`")
_LITERAL = re.compile(r"``(.+?)``", re.S)
_BORDER = re.compile(r"^(\s*)(=+)(\s+=+)*\s*$")


def _inline(text: str) -> str:
    """reST inline markup of one line as Markdown: roles and inline literals become code spans."""
    text = _ROLE.sub(lambda m: f"`{(m.group(1) or m.group(2)).strip()}`", text)
    return _LITERAL.sub(lambda m: f"`{m.group(1)}`", text)


def table_cell(text: str) -> str:
    """``text`` made safe for a Markdown pipe-table cell: each ``|`` escaped.  A code span holding a
    ``|`` loses its backticks (GitHub splits a cell at a pipe even inside a code span, Python-Markdown
    shows the backslash there; outside a code span ``\\|`` works in both).

    >>> print(table_cell("`|p| < r_min` and |a|"))
    \\|p\\| < r_min and \\|a\\|
    """
    parts = re.split(r"(`[^`]*`)", text.replace("\n", " "))
    out = []
    for part in parts:
        if part.startswith("`") and part.endswith("`") and len(part) > 1:
            out.append(re.sub(r"(?<!\\)\|", r"\\|", part[1:-1]) if "|" in part else part)
        else:
            out.append(re.sub(r"(?<!\\)\|", r"\\|", part))
    return "".join(out)


def _columns(border: str) -> list[int]:
    return [m.start() for m in re.finditer(r"=+", border)]


def _cells(line: str, starts: list[int]) -> list[str]:
    bounds = starts[1:] + [None]
    return [line[a:b].strip() if b is not None else line[a:].strip() for a, b in zip(starts, bounds)]


def _table(rows: list[str], starts: list[int], header: list[str] | None, indent: str) -> list[str]:
    """A reST simple table's rows as a Markdown pipe table (a row whose first cell is empty continues
    the row above; ``|`` in a cell is escaped)."""
    body: list[list[str]] = []
    for line in rows:
        cells = _cells(line, starts)
        if body and not cells[0]:
            body[-1] = [f"{a} {b}".strip() for a, b in zip(body[-1], cells)]
        else:
            body.append(cells)

    def row(cells: list[str]) -> str:
        return indent + "| " + " | ".join(table_cell(_inline(c)) for c in cells) + " |"

    head = header if header is not None else [""] * len(starts)
    return [row(head), indent + "|" + "---|" * len(starts), *map(row, body)]


def rst_to_markdown(text: str) -> str:
    """``text`` (a docstring, dedented) with its reST constructs as Markdown; see the module docstring.
    A doctest block runs from its first ``>>>`` line to the next blank line."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.lstrip()
        indent = line[:len(line) - len(stripped)]
        if stripped.startswith(">>>"):
            out.append(f"{indent}```pycon")
            while i < len(lines) and lines[i].strip():
                out.append(lines[i])
                i += 1
            out.append(f"{indent}```")
            continue
        border = _BORDER.match(line)
        if border:
            starts = _columns(line)
            j = i + 1
            blocks: list[list[str]] = [[]]
            while j < len(lines) and len(blocks) < 3:
                if _BORDER.match(lines[j]) and _columns(lines[j]) == starts:
                    blocks.append([])
                elif not lines[j].strip():
                    break
                else:
                    blocks[-1].append(lines[j])
                j += 1
            blocks = blocks[:-1]  # the part after the last border read
            if len(blocks) in (1, 2) and j > i + 1 and _BORDER.match(lines[j - 1]):
                if len(blocks) == 2:
                    header = [" ".join(c) for c in zip(*(_cells(r, starts) for r in blocks[0]))]
                    out.extend(_table(blocks[1], starts, [h.strip() for h in header], indent))
                else:
                    out.extend(_table(blocks[0], starts, None, indent))
                i = j
                continue
        if stripped.endswith("::") and not stripped.startswith(".."):
            line = line[:-1]
        out.append(line)
        i += 1
    # inline markup per run of lines outside code fences: a literal may span a line break
    chunks, fenced, run = [], False, []
    for line in out:
        if line.lstrip().startswith("```"):
            if run:
                chunks.append(_inline("\n".join(run)))
            chunks.append(line)
            run, fenced = [], not fenced
        elif fenced:
            chunks.append(line)
        else:
            run.append(line)
    if run:
        chunks.append(_inline("\n".join(run)))
    return "\n".join(chunks) + ("\n" if text.endswith("\n") else "")


def sections(doc: str | None) -> dict[str, str]:
    """A docstring split at its ``## Name`` lines: ``{"": text before the first, "Name": its text}``,
    each dedented and stripped.

    >>> sections("Summary.\\n\\n    ## Rewards\\n\\n    r = 1\\n    ")
    {'': 'Summary.', 'Rewards': 'r = 1'}
    """
    out: dict[str, list[str]] = {"": []}
    name = ""
    for line in inspect.cleandoc(doc or "").splitlines():
        if line.startswith("## "):
            name = line[3:].strip()
            out[name] = []
        else:
            out[name].append(line)
    return {k: "\n".join(v).strip() for k, v in out.items()}


def replace_tables(text: str, by: str = "") -> str:
    """``text`` with each reST simple table replaced by the text ``by`` (a page that generates the
    table from the code puts that one in its place).

    >>> replace_tables("Codes:\\n\\n==  ==\\na   b\\n==  ==\\n\\nAfter.", "TABLE")
    'Codes:\\n\\nTABLE\\n\\nAfter.'
    """
    lines = text.splitlines()
    keep: list[str] = []
    i = 0
    while i < len(lines):
        if _BORDER.match(lines[i]):
            starts = _columns(lines[i])
            j, borders = i + 1, 1
            while j < len(lines) and lines[j].strip():
                if _BORDER.match(lines[j]) and _columns(lines[j]) == starts:
                    borders += 1
                j += 1
            if borders >= 2:
                keep.extend(by.splitlines())
                i = j
                continue
        keep.append(lines[i])
        i += 1
    return "\n".join(keep).strip()
