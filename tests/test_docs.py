"""What the README and docs/ show is in the repository: every relative link resolves to a tracked file.

A result that is linked but ignored by git (a report's metrics, a GIF) would be lost with the machine that
made it; this is checked here, not just that the file exists on this machine.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from .links import LINK, broken_links

ROOT = Path(__file__).resolve().parents[1]
MARKDOWN = sorted([ROOT / "README.md", *ROOT.glob("packages/*/README.md"), *(ROOT / "docs").rglob("*.md")])


@pytest.mark.parametrize("markdown", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves_to_a_file_git_keeps(markdown: Path) -> None:
    assert broken_links(markdown) == []
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return
    targets = [
        str((markdown.parent / t.split("#")[0]).resolve().relative_to(ROOT))
        for t in LINK.findall(markdown.read_text())
        if not t.startswith(("http://", "https://", "mailto:", "#"))
    ]
    if not targets:
        return
    ignored = subprocess.run(
        ["git", "check-ignore", "--no-index", *targets], cwd=ROOT, capture_output=True, text=True
    ).stdout.split()
    assert ignored == [], f"linked from {markdown.name} but ignored by git (would not be committed): {ignored}"
