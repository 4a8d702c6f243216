"""The atomic-write helpers (a file, a checkpoint folder): all or nothing, nothing left behind on failure."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from ai_agent.files import atomic_write, atomic_write_text, replace_folder


def test_a_write_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "metrics.csv"
    atomic_write_text(target, "old\n")
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.csv"]


def test_writers_that_pick_the_format_by_suffix_work(tmp_path: Path) -> None:
    target = tmp_path / "episode_000010.npy"
    atomic_write(target, lambda tmp: np.save(tmp, np.arange(3)))  # np.save would add .npy to a name without it
    assert np.array_equal(np.load(target), np.arange(3))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode_000010.npy"]


def test_a_failing_writer_leaves_the_old_file_untouched(tmp_path: Path) -> None:
    target = tmp_path / "checkpoint.pt"
    atomic_write_text(target, "complete")

    def half_then_fail(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError, match="killed mid-write"):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"]


def test_write_gif_writes_every_frame_at_the_given_rate(tmp_path: Path) -> None:
    from PIL import Image

    from ai_agent.gif import write_gif

    frames = [np.full((8, 8, 3), 40 * k, dtype=np.uint8) for k in range(5)]
    write_gif(frames, tmp_path / "episode.gif", fps=4)
    with Image.open(tmp_path / "episode.gif") as gif:
        assert gif.n_frames == 5 and gif.info["duration"] == 250
    with pytest.raises(ValueError, match="no frames"):
        write_gif([], tmp_path / "empty.gif", fps=4)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.gif"]


def test_a_folder_is_replaced_whole_or_not_at_all(tmp_path: Path) -> None:
    target = tmp_path / "checkpoint"

    def fill(text: str, fail: bool = False) -> Callable[[Path], None]:
        def write(folder: Path) -> None:
            (folder / "agent.pt").write_text(text)
            if fail:
                raise OSError("disk full")
            (folder / "runner.pt").write_text(text)

        return write

    replace_folder(target, fill("first"))
    replace_folder(target, fill("second"))
    assert {p.name: p.read_text() for p in target.iterdir()} == {"agent.pt": "second", "runner.pt": "second"}
    with pytest.raises(OSError, match="disk full"):
        replace_folder(target, fill("third", fail=True))
    assert {p.name: p.read_text() for p in target.iterdir()} == {"agent.pt": "second", "runner.pt": "second"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]  # no .tmp or .old left behind


def test_temporary_names_are_unique_and_a_killed_writer_s_leftovers_are_removed(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    from ai_agent.files import _temporary_name

    names = {_temporary_name("checkpoint") for _ in range(100)}
    assert len(names) == 100 and all(f"-{os.getpid()}-" in n for n in names)
    assert _temporary_name("metrics", ".csv").endswith(".csv")  # writers that pick the format by suffix
    # A process that died mid-swap (on this host) left its temporary; a live process's one is not touched.
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    leftover = tmp_path / _temporary_name("checkpoint").replace(f"-{os.getpid()}-", f"-{dead.stdout.strip()}-")
    leftover.mkdir()
    live = tmp_path / _temporary_name("checkpoint").replace(f"-{os.getpid()}-", f"-{os.getppid()}-")
    live.mkdir()
    replace_folder(tmp_path / "checkpoint", lambda folder: (folder / "runner.pt").write_text("done"))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["checkpoint", live.name])


def test_hold_folder_admits_one_process_names_it_and_is_reentrant_within_it(tmp_path: Path) -> None:
    import os
    import socket
    import subprocess
    import sys

    from ai_agent.files import LOCK_OWNER_FILE, FolderInUseError, hold_folder

    folder = tmp_path / "out"
    with hold_folder(folder), hold_folder(folder):  # re-entrant: the bench's CLI and run_bench both take it
        assert (folder / LOCK_OWNER_FILE).exists()
        code = (
            "import sys\n"
            "from ai_agent.files import FolderInUseError, hold_folder\n"
            "try:\n"
            f"    with hold_folder({str(folder)!r}):\n"
            "        print('acquired')\n"
            "except FolderInUseError as e:\n"
            "    print(e)\n"
        )
        other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        assert f"is in use by another run (pid {os.getpid()} on host {socket.gethostname()}: " in other.stdout
    assert not (folder / LOCK_OWNER_FILE).exists()
    # Released: another process takes it; a process killed while holding it leaves no stale lock.
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert other.stdout.strip() == "acquired", other.stderr
    killed = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"import time\nfrom ai_agent.files import hold_folder\nwith hold_folder({str(folder)!r}):\n"
            "    print('held', flush=True)\n    time.sleep(600)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert killed.stdout is not None and killed.stdout.readline().strip() == "held"
    with pytest.raises(FolderInUseError, match=f"pid {killed.pid} on host"), hold_folder(folder):
        pass
    killed.kill()
    killed.wait()
    with hold_folder(folder):
        pass
