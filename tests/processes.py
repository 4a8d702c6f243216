"""A second process holding a run folder, for the tests that two runs on one folder are refused."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def folder_held_elsewhere(folder: Path) -> Iterator[int]:
    """Another process holds ``folder`` (``ai_agent.files.hold_folder``) while the block runs; yields its pid."""
    script = (
        "import sys\n"
        "from ai_agent.files import hold_folder\n"
        f"with hold_folder({str(folder)!r}):\n"
        "    print('held', flush=True)\n"
        "    sys.stdin.readline()\n"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        yield holder.pid
    finally:
        assert holder.stdin is not None
        holder.stdin.close()
        holder.wait(timeout=30)
