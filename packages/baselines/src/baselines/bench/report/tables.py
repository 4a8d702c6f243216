"""The report's Markdown tables of a task: over seeds, per seed, and every agent at the same progress."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from baselines.bench.report.runs import LABELS, RunSummary, hole_flags, task_hole_rows
from baselines.bench.report.statistics import per_seed_cell, pooled_rate_cell, stat_cell
from baselines.config import AGENTS, SAC_AGENTS


def first_success_cell(runs: list[RunSummary]) -> str:
    values = [r.first_success for r in runs]
    reached = [v for v in values if not math.isnan(v)]
    if not reached:
        # Seeds of a run under way may have trained different numbers of episodes: name the range.
        lengths = sorted({len(r.rows) for r in runs})
        span = f"{lengths[0]}–{lengths[-1]}" if len(lengths) > 1 else f"{lengths[0]}"
        return f"never in {span} (0/{len(runs)})"
    return f"{stat_cell(reached, '.0f')} ({len(reached)}/{len(runs)})"


def table(task: str, runs: dict[tuple[str, str], list[RunSummary]]) -> str:
    # Coverage after the same number of episodes for every agent (SAC may train more episodes).
    common = min(len(r.rows) for (t, _), group in runs.items() if t == task for r in group)
    header = (
        "| agent | seeds | episodes | episodes to first success | success, last 10 % | final eval return "
        f"| coverage (%) | coverage at episode {common} (%) | max ball height (m) | env steps/s | planning Hz "
        "| wall time (min) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for agent in AGENTS:
        group = runs.get((task, agent))
        if not group:
            continue
        episodes = sorted({len(r.rows) for r in group})
        unfinished = sum(not r.finished for r in group)
        lines.append(
            "| "
            + " | ".join(
                [
                    LABELS[agent],
                    str(len(group)) + (f" ({unfinished} unfinished)" if unfinished else ""),
                    "/".join(map(str, episodes)),
                    first_success_cell(group),
                    pooled_rate_cell([r.late_successes for r in group]),
                    per_seed_cell([r.final_eval_return for r in group], ".3f"),
                    stat_cell([r.last["coverage"] for r in group], ".1f", 100.0),
                    stat_cell([r.rows[common - 1]["coverage"] for r in group], ".1f", 100.0),
                    stat_cell([r.last["max_height"] for r in group], ".3f"),
                    stat_cell([r.steps_per_s for r in group], ".1f"),
                    stat_cell([r.planning_hz for r in group], ".2f"),
                    stat_cell([r.last["wall_s"] for r in group], ".2f", 1 / 60),
                ]
            )
            + " |"
        )
    return header + "\n".join(lines) + "\n"


def seed_table(task: str, runs: dict[tuple[str, str], list[RunSummary]], bench: Path | None = None) -> str:
    """Per seed: the first successful episode, how many evaluations had a success, and coverage and highest
    ball at fixed episode counts and at the longest run's last episode."""
    longest = max(len(r.rows) for (t, _), group in runs.items() if t == task for r in group)
    marks = [m for m in (40, 100, 200, 300, 500, 1000, 2000, 3000, 5000, 10000) if m < longest] + [longest]
    holes = bool(task_hole_rows(task))
    header = (
        "| agent | seed | episodes | first success | first eval success | evaluations with a success | successes | "
        + " | ".join(f"coverage / highest at {m} (% / m)" for m in marks)
        + (" | fell into a hole (episodes, median step)" if holes else "")
        + " | files |\n|---|---|---|---|---|---|---|"
        + "---|" * (len(marks) + 1 + holes)
        + "\n"
    )
    lines = []
    for agent in AGENTS:
        for run in runs.get((task, agent), []):
            first, first_eval = run.first_success, run.first_eval_success
            cells = [
                f"{100 * run.rows[m - 1]['coverage']:.1f} / {run.rows[m - 1]['max_height']:+.3f}"
                if m <= len(run.rows)
                else "—"
                for m in marks
            ]
            successes = int(sum(r["success"] > 0 for r in run.rows))
            evaluated = [r["eval_success"] for r in run.rows if not math.isnan(r["eval_success"])]
            evaluations = f"{sum(e > 0 for e in evaluated)} of {len(evaluated)}"
            where = run.folder.relative_to(bench) if bench is not None else run.folder
            files = f"[metrics]({where}/metrics.csv)"  # TensorBoard's logs are beside it, not kept in git
            if holes:
                cells.append(_falls(run))
            lines.append(
                f"| {LABELS[agent]} | {run.seed} | {len(run.rows)} | "
                + ("never" if math.isnan(first) else f"{first:.0f}")
                + " | "
                + ("never" if math.isnan(first_eval) else f"after {first_eval:.0f}")
                + f" | {evaluations} | {successes} | "
                + " | ".join(cells)
                + f" | {files} |"
            )
    return header + "\n".join(lines) + "\n"


PROGRESS_POINTS = (100, 500, 1000, 2000, 3000, 5000, 10000)
"""The MPC agents' episode counts at which :func:`progress_table` compares the agents."""


def progress_table(task: str, runs: dict[tuple[str, str], list[RunSummary]], sac_factor: int = 1) -> str:
    """Every agent at the same training progress: after N episodes of the MPC agents and N x ``sac_factor``
    of SAC's and SAC + HER's (the bench's ``sac_episode_factor``), for each N of ``PROGRESS_POINTS`` that
    some run has reached. Per agent, over its seeds that reached the point: the seeds with a training
    success, the successes, the coverage, and on a task with holes the training episodes in which the ball
    got above each row of holes and in which it fell into one; with the ratio of active inference's coverage
    and upper-row count to the agent's. Empty without runs."""
    groups = {a: runs[(task, a)] for a in AGENTS if runs.get((task, a))}
    if not groups:
        return ""

    def scale(agent: str) -> int:
        return sac_factor if agent in SAC_AGENTS else 1

    reached = max(len(r.rows) // scale(a) for a, g in groups.items() for r in g)
    points = [n for n in PROGRESS_POINTS if n <= reached] or [reached]
    rows = task_hole_rows(task)
    names = [f"above y = {y:+.3f} m" for y in rows] + (["fell into a hole"] if rows else [])
    header = "| after N | agent | episodes | seeds there | seeds with a success | successes | coverage (%) | "
    header += "active inference ÷ it |" + "".join(f" {n} (episodes, fraction) |" for n in names)
    header += " active inference ÷ it (upper row) |" if rows else ""
    lines = [header, "|" + "---|" * (header.count("|") - 1)]

    def measured(group: list[RunSummary], episodes: int) -> dict[str, Any]:
        there = [r for r in group if len(r.rows) >= episodes]
        counts, recorded = [0] * len(names), 0
        for run in there if rows else []:
            index, flags, _ = hole_flags(run, len(rows), episodes)
            recorded += len(index)
            counts = [c + int(f) for c, f in zip(counts, flags.sum(axis=0), strict=True)]
        coverage = [100 * r.rows[episodes - 1]["coverage"] for r in there]
        successes = [int(sum(x["success"] > 0 for x in r.rows[:episodes])) for r in there]
        return {"there": there, "coverage": coverage, "successes": successes, "counts": counts, "recorded": recorded}

    def ratio(mine: float, theirs: float) -> str:
        if math.isnan(mine) or math.isnan(theirs):
            return "—"
        return f"{mine / theirs:.1f}×" if theirs > 0 else ("∞" if mine > 0 else "—")

    for n in points:
        found = {a: measured(g, n * scale(a)) for a, g in groups.items()}
        ai = found.get("ai")
        ai_coverage = float(np.mean(ai["coverage"])) if ai and ai["there"] else math.nan
        ai_upper = float(ai["counts"][len(rows) - 1]) if ai and ai["recorded"] and rows else math.nan
        for agent, m in found.items():
            if not m["there"]:
                continue
            coverage = per_seed_cell(m["coverage"], ".1f")
            cells = [
                str(n),
                LABELS[agent],
                str(n * scale(agent)),
                f"{len(m['there'])} of {len(groups[agent])}",
                str(sum(s > 0 for s in m["successes"])),
                str(sum(m["successes"])),
                coverage,
                "—" if agent == "ai" else ratio(ai_coverage, float(np.mean(m["coverage"]))),
            ]
            if rows:
                total = m["recorded"]
                cells += [f"{c} ({c / total:.3f})" if total else "—" for c in m["counts"]]
                upper = float(m["counts"][len(rows) - 1]) if total else math.nan
                cells.append("—" if agent == "ai" else ratio(ai_upper, upper))
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _falls(run: RunSummary) -> str:
    """In how many of a run's episodes the ball fell into a hole, of those that recorded it, and the median
    step of the fall ("—" for a run recorded before the column existed)."""
    index, _, trapped = hole_flags(run, 0)
    if not len(index):
        return "—"
    steps = trapped[~np.isnan(trapped)]
    return f"{len(steps)} of {len(index)}" + (f", step {np.median(steps):.0f}" if len(steps) else "")
