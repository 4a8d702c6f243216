"""The information map: its grid arithmetic, its summary, and that making it inside a run changes nothing."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.information_map import _spearman, main, summarize, visits_around
from baselines.runner import TIMING_FIELDS, read_metrics


def test_visits_around_sums_the_cells_whose_centres_are_nearest_each_point() -> None:
    rng = np.random.default_rng(0)
    counts = rng.integers(0, 5, size=(10, 10))
    half = (0.5, 1.0)
    xs, ys = np.array([-0.25, 0.25]), np.array([-0.5, 0.0, 0.5])
    got = visits_around(counts, half, xs, ys)
    expected = np.zeros((3, 2), dtype=np.int64)
    for row in range(10):
        for col in range(10):
            cx, cy = -0.5 + (col + 0.5) * 0.1, -1.0 + (row + 0.5) * 0.2
            c = int(np.argmin(np.abs(xs - cx) + 1e-9 * np.arange(2)))  # ties go to the lower point
            r = int(np.argmin(np.abs(ys - cy) + 1e-9 * np.arange(3)))
            expected[r, c] += counts[row, col]
    np.testing.assert_array_equal(got, expected)
    assert got.sum() == counts.sum()


def test_spearman_and_the_summary() -> None:
    assert _spearman(np.array([1.0, 2, 3, 4]), np.array([10.0, 20, 30, 40])) == pytest.approx(1.0)
    assert _spearman(np.array([1.0, 2, 3, 4]), np.array([4.0, 3, 2, 1])) == pytest.approx(-1.0)
    # Ties share their mean rank: ranks (0, 1.5, 1.5, 3) against (0, 1, 2, 3).
    tied = np.array([0.0, 1.5, 1.5, 3.0])
    expected = np.corrcoef(tied, np.arange(4.0))[0, 1]
    assert _spearman(np.array([0.0, 5, 5, 9]), np.array([1.0, 2, 3, 4])) == pytest.approx(expected)
    assert math.isnan(_spearman(np.ones(4), np.arange(4.0)))
    info = np.array([[1.0, 3.0], [5.0, 7.0]])
    visits = np.array([[9, 4], [0, 0]])
    summary = summarize({"information_gain": info}, visits)
    assert summary["information_gain_start_row"] == 2.0 and summary["information_gain_never_visited"] == 6.0
    assert summary["ratio_never_to_start"] == 3.0 and summary["never_visited_cells"] == 2.0
    assert summary["spearman_visits_information"] < 0


def _bench(out: Path, *extra: str) -> None:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    args = ["--preset", "smoke", "--tasks", "TiltedPushing-v0", "--agents", "ai", "--set", "gif=false"]
    result = subprocess.run(
        [sys.executable, "-m", "baselines.bench", "--out", str(out), "--no-progress", *args, *extra],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]


@pytest.mark.slow
def test_a_map_made_inside_a_run_leaves_the_run_unchanged_and_the_command_maps_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _bench(tmp_path / "plain", "--no-report")  # its report lacks the maps' section: the smoke bench's test
    _bench(tmp_path / "mapped", "--set", "information_maps=[2]")
    run = tmp_path / "mapped" / "TiltedPushing-v0" / "ai" / "seed0"
    plain = read_metrics(tmp_path / "plain" / "TiltedPushing-v0" / "ai" / "seed0" / "metrics.csv")
    mapped = read_metrics(run / "metrics.csv")
    for a, b in zip(plain, mapped, strict=True):
        for key in a:
            if key not in TIMING_FIELDS:
                assert a[key] == b[key] or (math.isnan(a[key]) and math.isnan(b[key])), key
    folder = run / "maps" / "episode_000002"
    rows = list(csv.DictReader((folder / "information_map.csv").open()))
    assert len(rows) == 7 * 8
    assert all(math.isfinite(float(r["information_gain"])) and float(r["information_gain"]) >= 0 for r in rows)
    assert all(0.0 <= float(r["saturated_fraction"]) <= 1.0 for r in rows)
    # The visits it counts are the run's at that episode: 2 episodes of 30 steps, all on the default grid's table.
    assert 0 < sum(int(r["visits"]) for r in rows) <= 60
    summary = json.loads((folder / "information_map.json").read_text())
    assert summary["episodes"] == 2 and summary["information_gain_start_row"] > 0
    for name in ("information_map.png", "information_dimensions.png"):
        assert (folder / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "plain" / "TiltedPushing-v0" / "ai" / "seed0" / "maps").exists()
    # The report tabulates the map's summary and shows seed 0's figure.
    report = (tmp_path / "mapped" / "report.md").read_text()
    assert "## Where the agent expects information" in report
    assert "(TiltedPushing-v0/ai/seed0/maps/episode_000002/information_map.png)" in report
    assert "| TiltedPushing-v0 | active inference | 0 | 2 |" in report

    # The command, on the finished run (its published agent), on a grid of its own.
    out = tmp_path / "map"
    main([str(run), "--out", str(out), "--xs=-0.1:0.1:2", "--ys=-0.15:0.05:3", "--no-progress"])
    rows = list(csv.DictReader((out / "information_map.csv").open()))
    assert [(float(r["x"]), float(r["y"])) for r in rows[:3]] == [(-0.1, -0.15), (0.1, -0.15), (-0.1, -0.05)]
    assert len(rows) == 6 and all(math.isfinite(float(r["information_gain"])) for r in rows)
    assert json.loads((out / "information_map.json").read_text())["episodes"] == 3

    # The finished run keeps no checkpoint of use to a clone, only final/: both evaluation commands load it and
    # agree on the same held-out episodes.
    from ai_agent.cli import main as ai_agent_main
    from baselines.evaluate import evaluate_run

    shutil.rmtree(run / "checkpoint")
    bench = evaluate_run(run, episodes=2)
    capsys.readouterr()
    assert ai_agent_main(["eval", "--checkpoint", str(run), "--import", "tilted_envs", "--episodes", "2"]) == 0
    printed = capsys.readouterr().out
    assert f"return {bench['return_mean']:.3f} ± {bench['return_std']:.3f}" in printed, printed


def test_the_command_names_a_bad_grid_and_a_folder_that_is_not_a_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main([str(tmp_path), "--xs=-0.1:0.1"])
    assert "expected LOW:HIGH:COUNT" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([str(tmp_path)])
    assert "is not a bench run folder" in capsys.readouterr().err


def test_a_map_scores_a_fixed_std_model_with_another_std_and_puts_it_back() -> None:
    import gymnasium as gym

    import tilted_envs  # noqa: F401
    from ai_agent import Agent
    from ai_agent.config import make_config
    from baselines.information_map import information_map

    env = gym.make("TiltedPushing-v1")
    small = ["planner.horizon=4", "planner.candidates=20", "planner.iterations=2", "planner.proposals=0"]
    agent = Agent(env.observation_space, env.action_space, make_config("fast", small))
    xs, ys = np.array([0.0]), np.array([-0.15, 0.1])
    preset = information_map(agent, env, xs, ys)
    wide = information_map(agent, env, xs, ys, objective_overrides=["model.fixed_std=0.1"])
    # A wider noise explains the members' disagreement as noise: less information, none of it clamped.
    assert np.all(wide["information_gain"] < preset["information_gain"])
    assert np.all(wide["saturated_fraction"] <= preset["saturated_fraction"])
    assert agent.dynamics.config.fixed_std == agent.dynamics.transition.fixed_std == 1e-3
    with pytest.raises(ValueError, match=r"only model\.fixed_std"):
        information_map(agent, env, xs, ys, objective_overrides=["model.members=3"])
    with pytest.raises(ValueError, match="must be a number, got 'wide'"):
        information_map(agent, env, xs, ys, objective_overrides=["model.fixed_std=wide"])
    with pytest.raises(ValueError, match="must be > 0"):
        information_map(agent, env, xs, ys, objective_overrides=["model.fixed_std=0"])
    assert agent.dynamics.config.fixed_std == 1e-3


def test_on_the_maze_a_map_leaves_out_the_starts_on_a_hole_and_its_summary_ignores_them(tmp_path: Path) -> None:
    import gymnasium as gym

    import tilted_envs  # noqa: F401
    from ai_agent import Agent
    from ai_agent.config import make_config
    from baselines.information_map import information_map

    env = gym.make("TiltedPushingMaze-v1")
    small = ["planner.horizon=4", "planner.candidates=20", "planner.iterations=2", "planner.proposals=0"]
    agent = Agent(env.observation_space, env.action_space, make_config("fast", small))
    # (-0.1, 0) lies in the lower left hole, (0, 0) in the gap between the lower pair.
    xs, ys = np.array([-0.1, 0.0]), np.array([-0.15, 0.0])
    result = information_map(agent, env, xs, ys)
    planned = np.isfinite(result["information_gain"])
    np.testing.assert_array_equal(planned, [[True, True], [False, True]])
    assert np.isnan(result["divergence"][1, 0]).all() and np.isfinite(result["divergence"][1, 1]).all()
    summary = summarize(result, np.array([[5, 3], [0, 0]]))
    assert summary["cells_on_holes"] == 1.0 and summary["never_visited_cells"] == 1.0
    assert summary["information_gain_never_visited"] == pytest.approx(result["information_gain"][1, 1])
    from baselines.information_map import write_map

    counts = np.zeros((50, 50))
    written = write_map(tmp_path, result, counts, np.array([[5, 3], [0, 0]]), env.unwrapped, xs, ys, "maze", 1, 1)
    assert written["cells_on_holes"] == 1.0 and (tmp_path / "information_map.png").exists()
    assert (tmp_path / "information_dimensions.png").exists()
    assert "nan" in (tmp_path / "information_map.csv").read_text().splitlines()[3]  # (-0.1, 0): on the hole
    with pytest.raises(ValueError, match="every start of the grid lies on a hole"):
        information_map(agent, env, np.array([-0.1]), np.array([0.0]))
