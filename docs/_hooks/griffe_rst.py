"""Griffe extension of the docs site: every docstring through :func:`agents.tools.docstrings.rst_to_markdown`
before mkdocstrings renders it (reST literals, roles, simple tables and doctest blocks as Markdown)."""

from __future__ import annotations

import griffe

from agents.tools.docstrings import rst_to_markdown


class RstToMarkdown(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rst_to_markdown(obj.docstring.value)
