"""Where the ball has been: a visitation grid over the table, its coverage and the highest point reached."""

from __future__ import annotations

import functools
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ai_agent.episodes import EpisodeResult
from ai_agent.files import atomic_write

__all__ = ["VisitationGrid", "VisitationRecorder"]


class VisitationGrid:
    """Counts of ball positions on a ``cells x cells`` grid over ``[-hx, hx] x [-hy, hy]`` (table frame, m).

    Row 0 is the bottom of the table (lowest y, downhill); plots flip it so uphill is at the top.
    Positions outside the area land in the edge cells, as the original's online histogram did.
    """

    def __init__(self, half_extents: tuple[float, float], cells: int = 50) -> None:
        hx, hy = half_extents
        if hx <= 0 or hy <= 0:
            raise ValueError(f"half_extents must be positive, got {half_extents}")
        if cells < 1:
            raise ValueError(f"cells must be >= 1, got {cells}")
        self.half_extents = (float(hx), float(hy))
        self.cells = cells
        self.counts = np.zeros((cells, cells), dtype=np.int64)
        self.max_height = -np.inf
        """Highest ball y seen (m, table frame; uphill is +y)."""

    def add(self, positions: NDArray[np.floating] | list[NDArray[np.floating]]) -> None:
        points = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if len(points) == 0:
            return
        hx, hy = self.half_extents
        col = np.clip(((points[:, 0] + hx) / (2 * hx) * self.cells).astype(np.int64), 0, self.cells - 1)
        row = np.clip(((points[:, 1] + hy) / (2 * hy) * self.cells).astype(np.int64), 0, self.cells - 1)
        np.add.at(self.counts, (row, col), 1)
        self.max_height = max(self.max_height, float(points[:, 1].max()))

    @property
    def coverage(self) -> float:
        """Fraction of the cells ever visited."""
        return float((self.counts > 0).mean())

    def state_dict(self) -> dict[str, Any]:
        return {"counts": self.counts.copy(), "max_height": self.max_height, "half_extents": self.half_extents}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if "counts" not in state:
            raise ValueError("the checkpoint holds no visitation counts: a run cannot resume its grid without them")
        counts = np.asarray(state["counts"])
        if counts.shape != self.counts.shape:
            raise ValueError(f"visitation counts of shape {counts.shape} do not fit a {self.counts.shape} grid")
        self.counts = counts.astype(np.int64).copy()
        self.max_height = float(state["max_height"])


class VisitationRecorder:
    """The run loop's recorder of where the ball went (``ai_agent.loop.Recorder``).

    After every training episode it adds the ball's positions (``info["ball_position"]`` of every step) to a
    :class:`VisitationGrid`, writes the ``coverage``, ``max_height`` (the run's) and ``episode_max_height``
    columns, and after the episodes
    named in ``snapshots`` (counted from 1) saves the cumulative counts as ``folder/episode_NNNNNN.npy``.
    """

    name = "grid"
    fields = ("coverage", "max_height", "episode_max_height")

    def __init__(self, grid: VisitationGrid, folder: Path, snapshots: Iterable[int] = ()) -> None:
        self.grid, self.folder, self.snapshots = grid, Path(folder), set(snapshots)
        self.folder.mkdir(parents=True, exist_ok=True)

    def record(self, episode: int, result: EpisodeResult, row: dict[str, Any]) -> None:
        positions = [np.asarray(info["ball_position"]) for info in result.infos]
        self.grid.add(positions)
        row["coverage"], row["max_height"] = self.grid.coverage, self.grid.max_height
        # This episode's highest ball (max_height is the run's, which hides whether later episodes go high).
        row["episode_max_height"] = max((float(p[1]) for p in positions), default=float("nan"))
        if episode + 1 in self.snapshots:
            path = self.folder / f"episode_{episode + 1:06d}.npy"
            atomic_write(path, functools.partial(_save_npy, counts=self.grid.counts))

    def state_dict(self) -> dict[str, Any]:
        return self.grid.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.grid.load_state_dict(state)


def _save_npy(path: Path, counts: np.ndarray) -> None:
    np.save(path, counts)
