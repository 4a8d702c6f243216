"""The relative links of Markdown files, for the tests that check they resolve."""

from __future__ import annotations

import re
from pathlib import Path

LINK = re.compile(r"\]\(([^)\s]+)\)")


def broken_links(markdown: Path) -> list[str]:
    """The relative link targets of ``markdown`` that do not exist (web links and anchors are not checked)."""
    broken = []
    for target in LINK.findall(markdown.read_text()):
        path = target.split("#")[0]
        if path and not path.startswith(("http://", "https://", "mailto:")) and not (markdown.parent / path).exists():
            broken.append(target)
    return broken
