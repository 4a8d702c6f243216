"""Table layouts: plain dataclasses that describe the table, its holes and the target zone.

Everything is in the *table frame*: the origin is the centre of the table's top surface, ``x`` runs
across the table, ``y`` runs up the slope and ``z`` is the table normal. Units are metres.

A layout knows nothing about MuJoCo beyond :meth:`TableLayout.mjcf_geoms`, which turns it into
the ``<geom>`` elements of the static table body.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

__all__ = ["MAZE_HOLES_NORMALIZED", "Rect", "TableLayout", "maze_layout", "plain_layout"]


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle ``[x0, x1] x [y0, y1]`` in the table plane (metres)."""

    x0: float
    x1: float
    y0: float
    y1: float

    def __post_init__(self) -> None:
        if not (self.x0 < self.x1 and self.y0 < self.y1):
            raise ValueError(f"Rect needs x0 < x1 and y0 < y1, got {self}")

    def contains(self, x: float, y: float) -> bool:
        """Whether the point lies inside the rectangle, edges included."""
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    def overlaps(self, other: Rect) -> bool:
        """Whether the interiors of the two rectangles intersect (touching edges do not count)."""
        return self.x0 < other.x1 and other.x0 < self.x1 and self.y0 < other.y1 and other.y0 < self.y1

    @property
    def center(self) -> tuple[float, float]:
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))

    @property
    def half_size(self) -> tuple[float, float]:
        return (0.5 * (self.x1 - self.x0), 0.5 * (self.y1 - self.y0))


# The five holes of the original Maze (docs/environment.md), in coordinates normalized to the
# accessible half-extents (0.23, 0.265): (x0, x1, y0, y1).
MAZE_HOLES_NORMALIZED: tuple[tuple[float, float, float, float], ...] = (
    (-0.25, 0.25, 0.3, 0.5),  # 1: central, just below the target
    (-1.0, -0.2, -0.2, 0.0),  # 2: lower left
    (-1.0, -0.6, 0.0, 1.0),  # 3: left wall (an L-shaped pit together with 2)
    (0.2, 1.0, -0.2, 0.0),  # 4: lower right
    (0.6, 1.0, 0.0, 1.0),  # 5: right wall (an L-shaped pit together with 4)
)


@dataclass(frozen=True)
class TableLayout:
    """Geometry of the table top.

    Args:
        extents: outer size of the table (x, y), barriers included.
        barrier_width: width of the four rim barriers.
        barrier_height: height of the barriers above the surface.
        holes: rectangular pits in the accessible area (table frame, metres).
        hole_depth: depth of every pit below the surface.
        target_center: centre of the target zone.
        target_extents: full size (x, y) of the target zone.
        base_thickness: thickness of the slab under the pits.
    """

    extents: tuple[float, float] = (0.50, 0.57)
    barrier_width: float = 0.02
    barrier_height: float = 0.03
    holes: tuple[Rect, ...] = ()
    hole_depth: float = 0.04
    target_center: tuple[float, float] = (0.0, 0.16)
    target_extents: tuple[float, float] = (0.08, 0.05)
    base_thickness: float = 0.02
    _surface: tuple[Rect, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("barrier_width", "barrier_height", "hole_depth", "base_thickness"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"TableLayout.{name} must be > 0, got {value!r}")
        if min(self.extents) <= 2 * self.barrier_width:
            raise ValueError(
                f"TableLayout.extents {self.extents} must exceed twice the barrier width {self.barrier_width}"
            )
        hx, hy = self.accessible_half_extents
        inner = Rect(-hx, hx, -hy, hy)
        for i, hole in enumerate(self.holes):
            if not (inner.x0 <= hole.x0 and hole.x1 <= inner.x1 and inner.y0 <= hole.y0 and hole.y1 <= inner.y1):
                raise ValueError(f"hole {i} {hole} lies outside the accessible area {inner}")
            for j in range(i):
                if hole.overlaps(self.holes[j]):
                    raise ValueError(f"holes {j} and {i} overlap: {self.holes[j]} and {hole}")
        object.__setattr__(self, "_surface", _surface_boxes(inner, self.holes))

    @property
    def accessible_half_extents(self) -> tuple[float, float]:
        """Half-size of the area inside the barriers: (0.23, 0.265) by default."""
        return (0.5 * self.extents[0] - self.barrier_width, 0.5 * self.extents[1] - self.barrier_width)

    @property
    def target(self) -> Rect:
        cx, cy = self.target_center
        ex, ey = self.target_extents
        return Rect(cx - 0.5 * ex, cx + 0.5 * ex, cy - 0.5 * ey, cy + 0.5 * ey)

    @property
    def surface(self) -> tuple[Rect, ...]:
        """The surface boxes that cover the accessible area except the holes."""
        return self._surface

    def hole_index(self, x: float, y: float) -> int:
        """Index of the hole whose rectangle contains (x, y), or -1."""
        for i, hole in enumerate(self.holes):
            if hole.contains(x, y):
                return i
        return -1

    def mjcf_geoms(self) -> str:
        """The ``<geom>`` elements of the static table body, in the table frame.

        The surface boxes are ``hole_depth`` thick and sit on a base slab, so each hole is a pit of
        exactly ``hole_depth``; the barriers reach from the slab to ``barrier_height`` above the surface.
        """
        _, hy = self.accessible_half_extents
        ox, oy = 0.5 * self.extents[0], 0.5 * self.extents[1]
        d, bw, bh, bt = self.hole_depth, self.barrier_width, self.barrier_height, self.base_thickness
        lines = [
            _box("table_base", (0.0, 0.0, -d - 0.5 * bt), (ox, oy, 0.5 * bt), "table_wood"),
        ]
        for i, r in enumerate(self._surface):
            (cx, cy), (sx, sy) = r.center, r.half_size
            lines.append(_box(f"table_surface{i}", (cx, cy, -0.5 * d), (sx, sy, 0.5 * d), "table_wood"))
        zc, zh = 0.5 * (bh - d), 0.5 * (bh + d)
        lines += [
            _box("barrier_bottom", (0.0, -oy + 0.5 * bw, zc), (ox, 0.5 * bw, zh), "barrier"),
            _box("barrier_top", (0.0, oy - 0.5 * bw, zc), (ox, 0.5 * bw, zh), "barrier"),
            _box("barrier_left", (-ox + 0.5 * bw, 0.0, zc), (0.5 * bw, hy, zh), "barrier"),
            _box("barrier_right", (ox - 0.5 * bw, 0.0, zc), (0.5 * bw, hy, zh), "barrier"),
        ]
        # Visual-only markers: the target zone and the hole floors (darker, so the pits read as pits).
        t = self.target
        (cx, cy), (sx, sy) = t.center, t.half_size
        lines.append(
            f'<geom name="target_zone" type="box" pos="{cx:.6g} {cy:.6g} 0.0005" size="{sx:.6g} {sy:.6g} 0.0005" '
            'material="target" contype="0" conaffinity="0" group="1"/>'
        )
        for i, r in enumerate(self.holes):
            (cx, cy), (sx, sy) = r.center, r.half_size
            lines.append(
                f'<geom name="hole{i}_floor" type="box" pos="{cx:.6g} {cy:.6g} {-d + 0.0005:.6g}" '
                f'size="{sx:.6g} {sy:.6g} 0.0005" material="hole" contype="0" conaffinity="0" group="1"/>'
            )
        return "\n      ".join(lines)


def _box(name: str, pos: tuple[float, float, float], size: tuple[float, float, float], material: str) -> str:
    p = " ".join(f"{v:.6g}" for v in pos)
    s = " ".join(f"{v:.6g}" for v in size)
    return f'<geom name="{name}" class="table" type="box" pos="{p}" size="{s}" material="{material}"/>'


def _surface_boxes(inner: Rect, holes: tuple[Rect, ...]) -> tuple[Rect, ...]:
    """Cover ``inner`` minus ``holes`` with few boxes: grid cells merged into row runs, then rows stacked.

    The same idea as the original's ``_invert_holes``; for the Maze it yields the original's six boxes.
    """
    if not holes:
        return (inner,)
    xs = sorted({inner.x0, inner.x1, *(h.x0 for h in holes), *(h.x1 for h in holes)})
    ys = sorted({inner.y0, inner.y1, *(h.y0 for h in holes), *(h.y1 for h in holes)})

    def free(x0: float, x1: float, y0: float, y1: float) -> bool:
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        return not any(h.x0 < cx < h.x1 and h.y0 < cy < h.y1 for h in holes)

    rows: list[tuple[float, float, list[tuple[float, float]]]] = []
    for y0, y1 in pairwise(ys):
        runs: list[tuple[float, float]] = []
        for x0, x1 in pairwise(xs):
            if free(x0, x1, y0, y1):
                if runs and runs[-1][1] == x0:
                    runs[-1] = (runs[-1][0], x1)
                else:
                    runs.append((x0, x1))
        if rows and rows[-1][2] == runs and rows[-1][1] == y0:
            rows[-1] = (rows[-1][0], y1, runs)
        else:
            rows.append((y0, y1, runs))
    return tuple(Rect(x0, x1, y0, y1) for y0, y1, runs in rows for x0, x1 in runs)


def plain_layout(**kwargs: Any) -> TableLayout:
    """The TiltedPushing table: no holes (``kwargs``: any other ``TableLayout`` field)."""
    return TableLayout(**kwargs)


def maze_layout(**kwargs: Any) -> TableLayout:
    """The TiltedPushingMaze table: the original's five holes, scaled to the accessible area."""
    base = TableLayout(**kwargs)
    hx, hy = base.accessible_half_extents
    holes = tuple(Rect(x0 * hx, x1 * hx, y0 * hy, y1 * hy) for x0, x1, y0, y1 in MAZE_HOLES_NORMALIZED)
    return TableLayout(**{**kwargs, "holes": holes})
