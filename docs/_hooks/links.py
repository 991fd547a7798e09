"""MkDocs hook of the docs site: a page's link to a file outside ``docs/`` (``../examples/x.py``, which
GitHub resolves in the repository) becomes its text, so ``mkdocs build --strict`` checks every link that
stays inside the site and the site has no dead one."""

from __future__ import annotations

import posixpath
import re

_LINK = re.compile(r"(?<!!)\[([^\]]+)\]\(([^)\s#]+)(#[^)\s]*)?\)")


def on_page_markdown(markdown, page, config, files, **kwargs):
    folder = posixpath.dirname(page.file.src_uri)

    def outside(m: re.Match) -> str:
        target = m.group(2)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("/"):
            return m.group(0)
        resolved = posixpath.normpath(posixpath.join(folder, target))
        return m.group(1) if resolved.startswith("../") else m.group(0)

    return _LINK.sub(outside, markdown)
