"""Files written all or nothing, so that a run killed at any moment leaves the old file or the new one.

One helper for every file the packages write while a run may be interrupted (checkpoints, metrics,
progress, visitation maps, GIFs, reports), and the one GIF writer of the agent's and the bench's commands.
It lives in ``ai_agent`` because both the loop and the bench (``baselines`` depends on ``ai_agent``, never
the reverse) need it; the env package writes nothing during training.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["atomic_write", "atomic_write_text", "write_gif"]


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> None:
    """Write ``path`` all or nothing: ``write(tmp)`` fills a temporary file beside it, which is flushed to
    disk (fsync) and renamed over ``path``; the directory entry is synced too.

    The temporary name keeps the suffix (``metrics.tmp.csv``), so writers that choose the format by the
    suffix (``np.save``, Pillow) work. If ``write`` raises, the temporary file is removed and ``path`` is
    untouched.
    """
    path = Path(path)
    tmp = path.with_name(f"{path.stem}.tmp{path.suffix}")
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    with contextlib.suppress(OSError):  # not every file system lets a directory be opened and synced
        directory = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)


def atomic_write_text(path: str | Path, text: str) -> None:
    """``atomic_write`` of a text file (UTF-8)."""
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_gif(frames: list[Any], path: str | Path, fps: float) -> None:
    """Rendered ``rgb_array`` frames as a looping animated GIF at ``fps`` frames per second (atomically).

    Needs Pillow (``pip install pillow``; the bench installs it), imported only here.
    """
    try:
        from PIL import Image
    except ImportError:
        raise ImportError("writing a GIF needs Pillow: pip install pillow") from None
    if not frames:
        raise ValueError(f"no frames to write to {path}")
    images = [Image.fromarray(frame) for frame in frames]
    duration = max(1, round(1000 / fps))

    def save(tmp: Path) -> None:
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=duration, loop=0)

    atomic_write(path, save)
