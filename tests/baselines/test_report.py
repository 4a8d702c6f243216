"""The report's statistics: the interval over seeds and the note on runs identical across tasks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from baselines.bench.report import RunSummary, _stat, confidence_interval, identical_across_tasks
from baselines.config import TASKS


def test_the_interval_is_student_t_with_n_minus_1_degrees_of_freedom() -> None:
    lo, hi = confidence_interval([1.0, 2.0, 3.0])  # mean 2, s = 1, t(0.975, 2) = 4.303
    assert (lo, hi) == pytest.approx((2 - 4.303 / math.sqrt(3), 2 + 4.303 / math.sqrt(3)))
    values = list(np.random.default_rng(0).normal(size=40))  # beyond the table: the normal quantile
    half = 1.96 * np.std(values, ddof=1) / math.sqrt(40)
    assert confidence_interval(values) == pytest.approx((np.mean(values) - half, np.mean(values) + half))
    assert all(math.isnan(v) for v in confidence_interval([1.0]))


def test_table_cells_use_ddof_1_and_show_the_interval_from_three_seeds() -> None:
    assert _stat([1.0, 3.0], ".2f") == "2.00 ± 1.41"
    assert _stat([1.0, 2.0, 3.0], ".1f") == "2.0 ± 1.0 [-0.5, 4.5]"
    assert _stat([math.nan], ".1f") == "—"


def _run(task: str, agent: str, returns: list[float], wall: float) -> RunSummary:
    rows = [{"episode": float(i), "return": r, "wall_s": wall, "eval_return": math.nan} for i, r in enumerate(returns)]
    return RunSummary(task, agent, 0, Path("."), rows, True)


def test_runs_identical_on_both_tasks_are_named_and_timings_do_not_count() -> None:
    runs = {
        (TASKS[0], "sac"): [_run(TASKS[0], "sac", [0.1, 0.2], wall=1.0)],
        (TASKS[1], "sac"): [_run(TASKS[1], "sac", [0.1, 0.2], wall=9.0)],
        (TASKS[0], "ai"): [_run(TASKS[0], "ai", [0.1, 0.2], wall=1.0)],
        (TASKS[1], "ai"): [_run(TASKS[1], "ai", [0.1, 0.3], wall=1.0)],
    }
    assert identical_across_tasks(runs) == ["sac"]
