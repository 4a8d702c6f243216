"""The ball against the Maze's holes: which rows of holes it got above, and when it fell into one."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import tilted_envs  # noqa: F401
from ai_agent.episodes import EpisodeResult
from baselines.coverage import VisitationGrid
from baselines.holes import HoleRecorder, hole_rows


def _episode(heights: list[float], trapped_from: int | None = None) -> EpisodeResult:
    infos: list[dict[str, Any]] = [
        {"ball_position": np.array([0.0, y]), "trapped": trapped_from is not None and k >= trapped_from}
        for k, y in enumerate(heights)
    ]
    return EpisodeResult(0.0, False, len(infos), infos=infos)


def test_the_maze_has_two_rows_of_holes_the_lower_pair_and_the_central_hole() -> None:
    layout = gym.make("TiltedPushingMaze-v0").unwrapped.layout  # type: ignore[attr-defined]
    rows = hole_rows(layout)
    assert rows == pytest.approx((0.0, 0.5 * 0.265), abs=1e-6)  # the wall pits reach the top: no row
    assert hole_rows(gym.make("TiltedPushing-v0").unwrapped.layout) == ()  # type: ignore[attr-defined]


def test_the_recorder_counts_the_rows_passed_and_the_first_trapped_step() -> None:
    maze = HoleRecorder(gym.make("TiltedPushingMaze-v0").unwrapped.layout)  # type: ignore[attr-defined]
    row: dict[str, Any] = {}
    maze.record(0, _episode([-0.15, -0.05, -0.01]), row)
    assert row["hole_rows_passed"] == 0 and math.isnan(row["trapped_step"])
    maze.record(1, _episode([-0.15, 0.05, 0.10, 0.02], trapped_from=3), row)
    assert row["hole_rows_passed"] == 1 and row["trapped_step"] == 4  # steps counted from 1
    maze.record(2, _episode([-0.15, 0.05, 0.16]), row)
    assert row["hole_rows_passed"] == 2
    plain = HoleRecorder(gym.make("TiltedPushing-v0").unwrapped.layout)  # type: ignore[attr-defined]
    plain.record(0, _episode([0.2]), row)
    assert math.isnan(row["hole_rows_passed"]) and math.isnan(row["trapped_step"])


def test_a_grid_without_its_counts_is_refused_and_a_stateless_recorder_loads_nothing() -> None:
    grid = VisitationGrid((0.23, 0.265), cells=5)
    with pytest.raises(ValueError, match="holds no visitation counts"):
        grid.load_state_dict({})
    recorder = HoleRecorder(gym.make("TiltedPushingMaze-v0").unwrapped.layout)  # type: ignore[attr-defined]
    recorder.load_state_dict({})  # a checkpoint written before the recorder existed
    assert recorder.state_dict() == {}


def test_the_report_pools_the_seeds_episodes_per_row_and_the_falls(tmp_path: Any) -> None:
    from pathlib import Path

    from baselines.bench.report.runs import RunSummary
    from baselines.bench.report.sections import holes_section

    def run(seed: int, passed: list[float], trapped: list[float]) -> RunSummary:
        rows = [
            {"episode": float(i), "success": 0.0, "hole_rows_passed": p, "trapped_step": t}
            for i, (p, t) in enumerate(zip(passed, trapped, strict=True))
        ]
        return RunSummary("TiltedPushingMaze-v0", "ai", seed, Path("."), rows, True)

    nan = math.nan
    runs = {
        ("TiltedPushingMaze-v0", "ai"): [
            run(0, [0, 1, 2, 1], [5, nan, nan, 9]),
            run(1, [nan, 0, 0, 2], [nan, 3, nan, nan]),  # a row recorded before the columns existed: left out
        ]
    }
    lines = holes_section(runs, Path(str(tmp_path)))
    row = next(line for line in lines if line.startswith("| active inference"))
    # 7 episodes: above the lower row in 4, above the upper in 2, fell in 3 (steps 5, 9, 3: median 5).
    assert row == "| active inference | 7 | 2 | 0.571 | 0.286 | 0.429 | 5 |"
    assert (Path(str(tmp_path)) / "holes_TiltedPushingMaze-v0.png").exists()
    assert holes_section({("TiltedPushing-v0", "ai"): runs[("TiltedPushingMaze-v0", "ai")]}, Path(str(tmp_path))) == []


def test_the_per_seed_table_says_how_often_and_when_the_ball_fell_into_a_hole() -> None:
    from pathlib import Path

    from baselines.bench.report.runs import RunSummary
    from baselines.bench.report.tables import seed_table

    nan = math.nan
    from baselines.runner import METRIC_FIELDS

    base = {**dict.fromkeys(METRIC_FIELDS, nan), "success": 0.0, "coverage": 0.1, "max_height": 0.0, "env_steps": 30.0}
    falls = [(nan, nan), (0, 7), (1, nan), (0, 12), (2, 3)]
    rows = [{"episode": float(i), **base, "hole_rows_passed": p, "trapped_step": t} for i, (p, t) in enumerate(falls)]
    maze = RunSummary("TiltedPushingMaze-v0", "ai", 0, Path("run"), rows, True)
    table = seed_table("TiltedPushingMaze-v0", {("TiltedPushingMaze-v0", "ai"): [maze]})
    assert "fell into a hole (episodes, median step)" in table.splitlines()[0]
    assert "| 3 of 4, step 7 |" in table  # episode 0 predates the columns
    plain = RunSummary("TiltedPushing-v0", "ai", 0, Path("run"), rows, True)
    assert "| evaluations with a success |" in table.splitlines()[0]
    assert "| 0 of 0 | 0 |" in table  # no evaluation was made, and no success
    evaluated = [{**r, "eval_success": e} for r, e in zip(rows, [nan, 0.0, 0.4, nan, 1.0], strict=True)]
    counted = seed_table(
        "TiltedPushing-v0",
        {("TiltedPushing-v0", "ai"): [RunSummary("TiltedPushing-v0", "ai", 0, Path("run"), evaluated, True)]},
    )
    assert "| 2 of 3 | 0 |" in counted
    assert "fell into" not in seed_table("TiltedPushing-v0", {("TiltedPushing-v0", "ai"): [plain]})


def test_the_progress_table_compares_the_agents_after_the_same_share_of_their_budgets() -> None:
    from pathlib import Path

    from baselines.bench.report.runs import RunSummary
    from baselines.bench.report.tables import progress_table

    nan = math.nan

    def run(agent: str, seed: int, passed: list[float], covered: float, success_at: int = -1) -> RunSummary:
        rows = [
            {
                "episode": float(i),
                "success": float(i == success_at),
                "coverage": covered * (i + 1) / len(passed),
                "hole_rows_passed": p,
                "trapped_step": 4.0 if p == 0 else nan,
            }
            for i, p in enumerate(passed)
        ]
        return RunSummary("TiltedPushingMaze-v0", agent, seed, Path("."), rows, True)

    # 100 MPC episodes; SAC trains 3x as many, so its row "after 100" counts its first 300 episodes.
    ai = [run("ai", 0, [2.0] * 60 + [0.0] * 40, 0.4, success_at=70), run("ai", 1, [1.0] * 100, 0.2)]
    sac = [run("sac", 0, [2.0] * 10 + [0.0] * 290, 0.15), run("sac", 1, [0.0] * 150, 0.1)]  # seed 1 not there yet
    table = progress_table(
        "TiltedPushingMaze-v0", {("TiltedPushingMaze-v0", "ai"): ai, ("TiltedPushingMaze-v0", "sac"): sac}, 3
    )
    lines = table.splitlines()
    assert "above y = +0.000 m (episodes, fraction)" in lines[0] and "above y = +0.133 m" in lines[0]
    # 200 ai episodes: 160 above the lower row, 60 above the upper one, 40 fell in; one seed succeeded once.
    assert lines[2] == (
        "| 100 | active inference | 100 | 2 of 2 | 1 | 1 | 30.0 (40.0 / 20.0) | — "
        "| 160 (0.800) | 60 (0.300) | 40 (0.200) | — |"
    )
    # SAC: only seed 0 has 300 episodes; coverage 30 / 15 = 2.0x, upper row 60 / 10 = 6.0x.
    assert (
        lines[3] == "| 100 | SAC | 300 | 1 of 2 | 0 | 0 | 15.0 | 2.0× | 10 (0.033) | 10 (0.033) | 290 (0.967) | 6.0× |"
    )
    plain = progress_table("TiltedPushing-v0", {("TiltedPushing-v0", "ai"): ai}, 3)
    assert "above y" not in plain and plain.splitlines()[2].startswith("| 100 | active inference | 100 | 2 of 2 |")


def test_the_per_seed_table_reads_each_seed_at_fixed_counts_and_at_the_longest_runs_end() -> None:
    from pathlib import Path

    from baselines.bench.report.runs import RunSummary
    from baselines.bench.report.tables import seed_table
    from baselines.runner import METRIC_FIELDS

    nan = math.nan

    def run(agent: str, episodes: int) -> RunSummary:
        base = {**dict.fromkeys(METRIC_FIELDS, nan), "success": 0.0, "max_height": 0.0}
        rows = [{**base, "episode": float(i), "coverage": (i + 1) / 1000} for i in range(episodes)]
        return RunSummary("TiltedPushing-v0", agent, 0, Path("run"), rows, True)

    table = seed_table(
        "TiltedPushing-v0",
        {("TiltedPushing-v0", "ai"): [run("ai", 60)], ("TiltedPushing-v0", "sac"): [run("sac", 180)]},
    )
    header = table.splitlines()[0]
    assert "at 40 (% / m)" in header and "at 100 (% / m)" in header and "at 180 (% / m)" in header
    assert "at 200" not in header
    ai, sac = (line for line in table.splitlines() if line.startswith(("| active", "| SAC")))
    assert ai.endswith("| 4.0 / +0.000 | — | — | [metrics](run/metrics.csv) |")  # 40 of its 60 episodes
    assert sac.endswith("| 4.0 / +0.000 | 10.0 / +0.000 | 18.0 / +0.000 | [metrics](run/metrics.csv) |")


def test_the_holes_curve_stops_at_the_episodes_every_seed_has() -> None:
    from baselines.bench.report.statistics import binned_fractions

    # Seed 0 has 5 episodes, seed 1 only 3: the bins are [0, 2) and [2, 3), over both seeds; seed 0's
    # episodes 3 and 4 (where only one seed would speak for the legend's two) are left out.
    flags = [
        (np.arange(5), np.array([True, False, True, True, True])),
        (np.arange(3), np.array([False, False, False])),
    ]
    centres, fractions = binned_fractions(flags, episodes=3, bin_episodes=2)
    assert centres == [1.0, 2.5]
    assert fractions == [0.25, 0.5]
    # A seed whose first episode lacks the columns (its index missing) counts only where it has them.
    centres, fractions = binned_fractions([(np.array([1]), np.array([True])), flags[1]], 3, 2)
    assert fractions == [1 / 3, 0.0]
