"""The ball against a table's holes: the rows of holes it can get above (``hole_rows``) and the run loop's
recorder of how many it got above and when it fell into one (``HoleRecorder``). Beside ``coverage`` (where the
ball has been on the table), which the recorder does not use."""

from __future__ import annotations

from typing import Any

import numpy as np

from ai_agent.episodes import EpisodeResult

__all__ = ["HoleRecorder", "hole_rows"]


def hole_rows(layout: Any) -> tuple[float, ...]:
    """The heights (table frame, m) of the top edges of a layout's holes that a ball can get above, lowest
    first: one row per distinct edge, holes that reach the table's top edge (the Maze's wall pits) left out.
    The Maze has two: the lower pair of holes (top edge at 0 m) and the central hole below the target."""
    top = layout.accessible_half_extents[1]
    return tuple(sorted({round(float(h.y1), 6) for h in layout.holes if h.y1 < top - 1e-6}))


class HoleRecorder:
    """The run loop's recorder of the ball against a layout's holes (``ai_agent.loop.Recorder``).

    ``hole_rows_passed``: how many of the layout's hole rows (:func:`hole_rows`) the ball got above in the
    episode (0 to their number; NaN on a table without holes). ``trapped_step``: the first step (counted from
    1) at which the ball lay in a hole (``info["trapped"]``), NaN if it never did.
    """

    name = "holes"
    fields = ("hole_rows_passed", "trapped_step")

    def __init__(self, layout: Any) -> None:
        self.rows = hole_rows(layout)

    def record(self, episode: int, result: EpisodeResult, row: dict[str, Any]) -> None:
        heights = [float(np.asarray(info["ball_position"])[1]) for info in result.infos]
        highest = max(heights, default=float("nan"))
        row["hole_rows_passed"] = float(sum(highest > r for r in self.rows)) if self.rows else float("nan")
        trapped = [k + 1 for k, info in enumerate(result.infos) if info.get("trapped", False)]
        row["trapped_step"] = float(trapped[0]) if trapped else float("nan")

    def state_dict(self) -> dict[str, Any]:
        return {}  # nothing carries over between episodes

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass
