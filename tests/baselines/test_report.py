"""The report's statistics: the interval over seeds, the note on runs identical across tasks, where the
evaluations sit on the axes, the latest visitation map of a run under way, its notes and segments."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from baselines.bench.report.runs import RunSummary, evaluation_points, identical_across_tasks, visit_maps
from baselines.bench.report.sections import notes_section, segments_section
from baselines.bench.report.statistics import confidence_interval, per_seed_cell, stat_cell
from baselines.bench.report.tables import first_success_cell
from baselines.config import TASKS


def test_the_interval_is_student_t_with_n_minus_1_degrees_of_freedom() -> None:
    lo, hi = confidence_interval([1.0, 2.0, 3.0])  # mean 2, s = 1, t(0.975, 2) = 4.303
    assert (lo, hi) == pytest.approx((2 - 4.303 / math.sqrt(3), 2 + 4.303 / math.sqrt(3)))
    values = list(np.random.default_rng(0).normal(size=40))  # beyond the table: the normal quantile
    half = 1.96 * np.std(values, ddof=1) / math.sqrt(40)
    assert confidence_interval(values) == pytest.approx((np.mean(values) - half, np.mean(values) + half))
    assert all(math.isnan(v) for v in confidence_interval([1.0]))


def test_table_cells_use_ddof_1_and_show_the_interval_from_three_seeds() -> None:
    assert stat_cell([1.0, 3.0], ".2f") == "2.00 ± 1.41"
    assert stat_cell([1.0, 2.0, 3.0], ".1f") == "2.0 ± 1.0 [-0.5, 4.5]"
    assert stat_cell([math.nan], ".1f") == "—"


def test_a_return_over_few_seeds_shows_each_seed_instead_of_an_interval() -> None:
    # The long run's final evaluation returns: a t interval over them would be [-5.461, 8.844].
    assert per_seed_cell([0.02946, 0.02954, 5.01612], ".3f") == "1.692 (0.029 / 0.030 / 5.016)"
    assert per_seed_cell([0.5, math.nan], ".1f") == "0.5 (0.5 / —)"
    assert per_seed_cell([2.0], ".1f") == "2.0"
    assert per_seed_cell([math.nan], ".1f") == "—"


def test_first_success_names_the_episodes_of_seeds_that_never_succeeded() -> None:
    def seed(episodes: int, success_at: int | None = None) -> RunSummary:
        rows = [{"episode": float(i), "success": float(i == success_at)} for i in range(episodes)]
        return RunSummary(TASKS[0], "ai", 0, Path("."), rows, False)

    assert first_success_cell([seed(500), seed(220)]) == "never in 220–500 (0/2)"
    assert first_success_cell([seed(40), seed(40)]) == "never in 40 (0/2)"
    assert first_success_cell([seed(40, success_at=9), seed(40)]) == "10 (1/2)"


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


def _evaluated(folder: Path, final: dict[str, float] | None) -> RunSummary:
    # 4 episodes of 30 steps; evaluations before episodes 1 and 3 (after 1 and 3 trained), success at the 2nd.
    evals = {1: (0.5, 0.0), 3: (1.5, 0.4)}
    rows = [
        {
            "episode": float(i),
            "env_steps": 30.0 * (i + 1),
            "success": 0.0,
            "eval_return": evals.get(i, (math.nan, math.nan))[0],
            "eval_success": evals.get(i, (math.nan, math.nan))[1],
        }
        for i in range(4)
    ]
    if final is not None:
        (folder / "final_eval.json").write_text(json.dumps({"episodes": 4, **final}))
    return RunSummary(TASKS[0], "ai", 0, folder, rows, final is not None)


def test_an_evaluation_sits_at_the_episodes_and_steps_trained_before_it_and_the_final_one_last(
    tmp_path: Path,
) -> None:
    run = _evaluated(tmp_path, {"eval_return": 2.5, "eval_success": 0.6})
    points = evaluation_points(run)
    assert points == {
        "episodes": [1, 3, 4],
        "env_steps": [30.0, 90.0, 120.0],
        "eval_return": [0.5, 1.5, 2.5],
        "eval_success": [0.0, 0.4, 0.6],
    }
    assert run.first_eval_success == 3
    (tmp_path / "unfinished").mkdir()
    unfinished = _evaluated(tmp_path / "unfinished", None)
    assert evaluation_points(unfinished)["episodes"] == [1, 3]


def test_the_visitation_maps_end_with_the_latest_checkpoint_of_a_run_under_way(tmp_path: Path) -> None:
    import torch

    from ai_agent.files import plain_values

    (tmp_path / "visits").mkdir()
    np.save(tmp_path / "visits" / "episode_000002.npy", np.ones((3, 3)))
    run = RunSummary(TASKS[0], "ai", 0, tmp_path, [], False)
    assert [e for e, _ in visit_maps([run])] == [2]
    (tmp_path / "checkpoint").mkdir()
    state = plain_values({"episode": 4, "grid": {"counts": np.full((3, 3), 7)}})
    torch.save(state, tmp_path / "checkpoint" / "runner.pt")
    maps = visit_maps([run])
    assert [e for e, _ in maps] == [2, 5] and maps[-1][1].sum() == 63


def test_the_report_shows_the_bench_s_notes_and_each_run_s_segments(tmp_path: Path) -> None:
    assert notes_section(tmp_path) == []
    (tmp_path / "notes.md").write_text("## What it shows\n\nNothing yet.\n")
    assert notes_section(tmp_path) == ["## What it shows\n\nNothing yet.", ""]
    folder = tmp_path / TASKS[0] / "ai" / "seed0"
    folder.mkdir(parents=True)
    segments = [
        {"commit": "aaa", "from_episode": 0, "started": "t0"},
        {"commit": "bbb", "from_episode": 5, "started": "t1"},
        {"commit": "ccc", "from_episode": 5, "started": "t2"},
    ]
    (folder / "segments.json").write_text(json.dumps(segments))
    run = RunSummary(TASKS[0], "ai", 0, folder, [{}] * 8, False)
    table = "\n".join(segments_section(tmp_path, {(TASKS[0], "ai"): [run]}))
    where = f"{TASKS[0]}/ai/seed0"
    assert f"| {where} | 1–5 | aaa | t0 |" in table
    assert f"| {where} | none kept | bbb | t1 |" in table  # stopped before its first checkpoint
    assert f"| {where} | 6–8 | ccc | t2 |" in table


def test_a_resume_from_an_older_state_replaces_the_segments_it_supersedes(tmp_path: Path) -> None:
    from baselines.runner import _add_segment, read_segments

    for start in (0, 5, 10, 5):  # the state of the segment at 10 was lost: the run resumed from 5 again
        _add_segment(tmp_path, start)
    assert [s["from_episode"] for s in read_segments(tmp_path)] == [0, 5]


def test_the_report_wraps_its_paragraphs_and_leaves_tables_and_code_alone() -> None:
    from baselines.bench.report.sections import wrap_prose

    paragraph = " ".join(["word"] * 60) + " [a link](figures/some_long_name.png) end"
    table = "| " + " | ".join(["cell"] * 40) + " |"
    code = "```bash\n" + "python -m x " + "--flag value " * 20 + "\n```"
    bullet = "- " + " ".join(["item"] * 40)
    text = "\n".join([paragraph, table, code, bullet, "## " + "Heading " * 20])
    wrapped = wrap_prose(text, width=50)
    lines = wrapped.split("\n")
    assert table in lines and code in wrapped and ("## " + "Heading " * 20) in lines
    prose = [line for line in lines if line.startswith(("word", "- item", "  item")) or "link" in line]
    assert all(len(line) <= 50 for line in prose) and len(prose) > 4
    assert "](figures/some_long_name.png)" in wrapped  # a link's target is never broken
    assert " ".join(wrapped.replace(table, "").replace(code, "").split()) == " ".join(
        text.replace(table, "").replace(code, "").split()
    )  # no word lost or changed
