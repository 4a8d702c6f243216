"""Files written all or nothing, so that a run killed at any moment leaves the old file or the new one.

One helper for every file the packages write while a run may be interrupted (metrics, progress,
visitation maps, GIFs, reports), one for the checkpoint folder, and the one GIF writer of the agent's and
the bench's commands.
It lives in ``ai_agent`` because both the loop and the bench (``baselines`` depends on ``ai_agent``, never
the reverse) need it; the env package writes nothing during training.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["atomic_write", "atomic_write_text", "replace_folder", "write_gif"]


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
    _sync_directory(path.parent)


def replace_folder(folder: str | Path, fill: Callable[[Path], Any]) -> None:
    """Replace ``folder`` with what ``fill(tmp)`` writes into a fresh ``<folder>.tmp``, never leaving less.

    A folder cannot be renamed over another in one step, so the old one is first renamed to
    ``<folder>.old`` and removed only once the new one is in place: a reader that finds no ``folder`` finds
    the previous one at ``<folder>.old`` (``fill`` should write its completion marker last). If ``fill``
    raises, ``folder`` is untouched.
    """
    final = Path(folder)
    tmp, old = final.with_name(f"{final.name}.tmp"), final.with_name(f"{final.name}.old")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        fill(tmp)
        for path in tmp.rglob("*"):  # on disk before the rename makes them the checkpoint
            if path.is_file():
                with open(path, "rb+") as f:
                    os.fsync(f.fileno())
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
    tmp.rename(final)
    _sync_directory(final.parent)
    shutil.rmtree(old, ignore_errors=True)


def _sync_directory(directory: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be opened and synced
        handle = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(handle)
        finally:
            os.close(handle)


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
