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

    from ai_agent.files import write_gif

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
