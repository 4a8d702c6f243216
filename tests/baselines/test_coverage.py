from __future__ import annotations

import numpy as np
import pytest

from baselines.coverage import VisitationGrid


def test_cells_coverage_and_height() -> None:
    grid = VisitationGrid((0.23, 0.265), cells=50)
    assert grid.coverage == 0.0
    # The bottom-left corner, the centre (twice) and the top-right corner.
    grid.add([np.array([-0.23, -0.265]), np.array([0.0, 0.0]), np.array([0.0, 0.0]), np.array([0.229, 0.264])])
    assert grid.counts[0, 0] == 1 and grid.counts[25, 25] == 2 and grid.counts[49, 49] == 1
    assert grid.counts.sum() == 4
    assert grid.coverage == pytest.approx(3 / 2500)
    assert grid.max_height == pytest.approx(0.264)


def test_out_of_range_lands_on_the_edges_and_rows_are_y() -> None:
    grid = VisitationGrid((0.2, 0.2), cells=4)
    grid.add(np.array([[5.0, -5.0], [-0.19, 0.15]]))
    # Row index follows y (row 0 = bottom of the table), column index follows x.
    assert grid.counts[0, 3] == 1 and grid.counts[3, 0] == 1
    assert grid.max_height == 0.15


def test_state_round_trip_and_shape_check() -> None:
    grid = VisitationGrid((0.2, 0.2), cells=5)
    grid.add(np.random.default_rng(0).uniform(-0.2, 0.2, size=(100, 2)))
    other = VisitationGrid((0.2, 0.2), cells=5)
    other.load_state_dict(grid.state_dict())
    assert np.array_equal(other.counts, grid.counts) and other.max_height == grid.max_height
    with pytest.raises(ValueError, match="do not fit a \\(6, 6\\) grid"):
        VisitationGrid((0.2, 0.2), cells=6).load_state_dict(grid.state_dict())
    with pytest.raises(ValueError, match="half_extents must be positive"):
        VisitationGrid((0.0, 0.2))
