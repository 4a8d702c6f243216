"""Files written all or nothing, so that a run killed at any moment leaves the old file or the new one, and
the lock that keeps two runs out of one folder.

One helper for every file the packages write while a run may be interrupted (metrics, progress,
visitation maps, GIFs, reports: the GIF writer is ``ai_agent.gif``), one for the checkpoint folder, and
``hold_folder``, which ``python -m ai_agent train`` and the bench take on their
``--out`` folder, and ``load_checkpoint``, through which every checkpoint is read (tensors and plain values
only: ``torch.load(weights_only=True)``). Temporary names carry the host, the process id and a random
part, so two writers never share, or delete, each other's temporary.
It lives in ``ai_agent`` because both the loop and the bench (``baselines`` depends on ``ai_agent``, never
the reverse) need it; the env package writes nothing during training.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import re
import secrets
import shutil
import socket
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = [
    "LOCK_FILE",
    "LOCK_OWNER_FILE",
    "FolderInUseError",
    "atomic_write",
    "atomic_write_text",
    "hold_folder",
    "load_checkpoint",
    "replace_folder",
]

LOCK_FILE = ".lock"
"""The lock file ``hold_folder`` takes in a folder (an OS lock on it: released when the process ends, even
by SIGKILL, so a killed run never leaves a stale lock)."""
LOCK_OWNER_FILE = ".lock.owner"
"""Beside the lock: who holds it (pid, host, command, as JSON), for the error a second process gets."""


def _temporary_name(stem: str, suffix: str = "") -> str:
    """A name for a temporary of ``stem`` that no other process or call picks: ``stem.tmp-HOST-PID-RANDOM``.

    The host and pid let a later writer recognise (and remove) the leftovers of a process that was killed
    mid-write on this host; the random part separates two writers of one process.
    """
    return f"{stem}.tmp-{_host()}-{os.getpid()}-{secrets.token_hex(4)}{suffix}"


def _host() -> str:
    """This host's name as it appears in temporary names (only letters, digits, ``_`` and ``.``)."""
    return re.sub(r"[^A-Za-z0-9_.]", "_", socket.gethostname()) or "host"


def _remove_stale_temporaries(directory: Path, stem: str, suffix: str = "") -> None:
    """Remove the temporaries of ``stem`` left by processes of this host that no longer run.

    A temporary of a live process (another writer, on this host or another one sharing the file system) is
    left alone: only its own process may remove it.
    """
    pattern = re.compile(rf"^{re.escape(stem)}\.tmp-(?P<host>.+)-(?P<pid>\d+)-[0-9a-f]{{8}}{re.escape(suffix)}$")
    host = _host()
    with contextlib.suppress(OSError):  # a directory that cannot be listed has nothing to clean
        for path in directory.iterdir():
            match = pattern.match(path.name)
            if match is None or match["host"] != host or _process_runs(int(match["pid"])):
                continue
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def _process_runs(pid: int) -> bool:
    """Whether process ``pid`` runs on this host (a process of another user counts as running)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> None:
    """Write ``path`` all or nothing: ``write(tmp)`` fills a temporary file beside it, which is flushed to
    disk (fsync) and renamed over ``path``; the directory entry is synced too.

    The temporary name is unique to this call and keeps the suffix (``metrics.tmp-HOST-PID-RANDOM.csv``), so
    writers that choose the format by the suffix (``np.save``, Pillow) work. If ``write`` raises, the
    temporary file is removed and ``path`` is untouched. The temporaries of ``path`` that killed processes
    of this host left behind are removed first.
    """
    path = Path(path)
    _remove_stale_temporaries(path.parent, path.stem, path.suffix)
    tmp = path.with_name(_temporary_name(path.stem, path.suffix))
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
    """Replace ``folder`` with what ``fill(tmp)`` writes into a fresh ``<folder>.tmp-HOST-PID-RANDOM``, never
    leaving less.

    A folder cannot be renamed over another in one step, so the old one is first renamed to
    ``<folder>.old`` and removed only once the new one is in place: a reader that finds no ``folder`` finds
    the previous one at ``<folder>.old`` (``fill`` should write its completion marker last). If ``fill``
    raises, ``folder`` is untouched. The temporaries that killed processes of this host left are removed
    first (the temporary of a live writer is not; two writers of one folder should hold ``hold_folder``).
    """
    final = Path(folder)
    tmp, old = final.with_name(_temporary_name(final.name)), final.with_name(f"{final.name}.old")
    _remove_stale_temporaries(final.parent, final.name)
    # The one fixed temporary name of earlier versions (a folder only they wrote, and removed on their next swap).
    shutil.rmtree(final.with_name(f"{final.name}.tmp"), ignore_errors=True)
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


class FolderInUseError(RuntimeError):
    """Another process holds the folder's lock (``hold_folder``); the message names it."""


# Folders this process holds, with how many times: hold_folder is re-entrant within a process (the bench's
# command line takes the lock, then run_bench takes it again), exclusive between processes.
_held: dict[Path, int] = {}
_held_guard = threading.Lock()


@contextlib.contextmanager
def hold_folder(folder: str | Path) -> Iterator[Path]:
    """Hold ``folder`` (created if missing) for this process: a second process gets ``FolderInUseError``.

    The lock is ``folder/.lock`` (an OS file lock through ``filelock``, released when the process ends, even
    when it is killed); the holder's pid, host and command are written to ``folder/.lock.owner`` so that
    the error a second process gets names them. Re-entrant within one process. Yields the folder.
    """
    from filelock import FileLock, Timeout

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = folder.resolve()
    with _held_guard:
        if key in _held:
            _held[key] += 1
            reentered = True
        else:
            reentered = False
    if reentered:
        try:
            yield folder
        finally:
            with _held_guard:
                _held[key] -= 1
        return
    lock = FileLock(folder / LOCK_FILE)
    try:
        lock.acquire(timeout=0)
    except Timeout:
        raise FolderInUseError(
            f"{folder} is in use by another run ({_describe_owner(folder)}); wait for it to finish or stop it, "
            "or choose another folder"
        ) from None
    try:
        owner = {"pid": os.getpid(), "host": socket.gethostname(), "command": " ".join(sys.argv)}
        atomic_write_text(folder / LOCK_OWNER_FILE, json.dumps(owner))
        with _held_guard:
            _held[key] = 1
        try:
            yield folder
        finally:
            with _held_guard:
                del _held[key]
            (folder / LOCK_OWNER_FILE).unlink(missing_ok=True)
    finally:
        lock.release()


def _describe_owner(folder: Path) -> str:
    """``pid 123 on host h: python -m ...`` from the holder's side file, or why it cannot be told."""
    try:
        owner = json.loads((folder / LOCK_OWNER_FILE).read_text())
        return f"pid {owner['pid']} on host {owner['host']}: {owner['command']}"
    except (OSError, ValueError, KeyError, TypeError):
        # The holder writes the file just after it takes the lock: it may not be there yet.
        return f"its holder has not recorded itself in {folder / LOCK_OWNER_FILE}"


def load_checkpoint(path: str | Path, what: str, map_location: str | None = "cpu") -> dict[str, Any]:
    """``torch.load(path, weights_only=True)``, or a ValueError naming ``path`` when the file needs unpickling
    anything other than tensors and plain Python values (which could run code) or is not a checkpoint."""
    try:
        state = torch.load(Path(path), map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(
            f"{path} is not {what} checkpoint this version reads: it holds objects other than tensors and plain "
            f"values, which are refused because unpickling them could run code ({reason})"
        ) from None
    except (RuntimeError, EOFError) as e:
        raise ValueError(f"{path} is not {what} checkpoint (torch.load: {e})") from None
    if not isinstance(state, dict):
        raise ValueError(f"{path} is not {what} checkpoint (it holds a {type(state).__name__}, not a dict)")
    return state


def plain_values(value: Any) -> Any:
    """``value`` with numpy arrays as tensors and numpy scalars as Python numbers: what ``torch.load``
    reads with ``weights_only=True``."""
    if isinstance(value, dict):
        return {k: plain_values(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(plain_values(v) for v in value)
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.array(value))
    if isinstance(value, np.generic):
        return value.item()
    return value
