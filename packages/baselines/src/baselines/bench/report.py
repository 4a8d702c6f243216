"""``report.md`` of a bench folder: a table per task, curves, visitation maps and GIFs.

Everything is read back from the run folders (``<task>/<agent>/seed<k>/``), so a report can be rebuilt
at any time, also of a bench that is still running or was interrupted.
"""

from __future__ import annotations

import itertools
import json
import math
import platform
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from ai_agent.files import atomic_write_text, load_checkpoint
from ai_agent.loop import RUN_STATE, find_checkpoint, read_final_evaluation
from baselines.bench.executor import available_cores
from baselines.bench.publish import relative_command
from baselines.config import AGENTS, KNOWN_TASKS, SAC_AGENTS
from baselines.runner import TIMING_FIELDS, code_commit, read_metrics, read_segments

__all__ = ["RunSummary", "collect", "write_report"]

LABELS = {"ai": "active inference", "non-intrinsic": "non-intrinsic MPC", "sac": "SAC", "sac-her": "SAC + HER"}
COLORS = {"ai": "tab:blue", "non-intrinsic": "tab:orange", "sac": "tab:purple", "sac-her": "tab:green"}


@dataclass
class RunSummary:
    task: str
    agent: str
    seed: int
    folder: Path
    rows: list[dict[str, float]]
    finished: bool

    @property
    def first_success(self) -> float:
        """Training episodes until the ball first reached the target (1-based); NaN if it never did."""
        for row in self.rows:
            if row["success"] > 0:
                return row["episode"] + 1
        return math.nan

    @property
    def first_eval_success(self) -> float:
        """Training episodes before the first evaluation in which the ball reached the target (the final
        evaluation counts, after the last episode); NaN if none did."""
        points = evaluation_points(self)
        hits = [e for e, v in zip(points["episodes"], points["eval_success"], strict=True) if v > 0]
        return hits[0] if hits else math.nan

    @property
    def late_success_rate(self) -> float:
        """Success rate over the last 10 % of the training episodes."""
        successes, episodes = self.late_successes
        return successes / episodes

    @property
    def late_successes(self) -> tuple[int, int]:
        """Successful episodes among the last 10 % of the training episodes, and their number."""
        n = max(1, math.ceil(0.1 * len(self.rows)))
        return int(sum(r["success"] > 0 for r in self.rows[-n:])), n

    @property
    def final_evaluation(self) -> dict[str, Any] | None:
        """The evaluation after the last training episode (``final_eval.json``), if it is of these rows'."""
        final = read_final_evaluation(self.folder)
        return final if final is not None and final["episodes"] == len(self.rows) else None

    @property
    def final_eval_return(self) -> float:
        """The final model's evaluation return; a run without one (cut short, or written before the final
        evaluation existed) gives its last in-training evaluation."""
        final = self.final_evaluation
        if final is not None:
            return float(final["eval_return"])
        evals = [r["eval_return"] for r in self.rows if not math.isnan(r["eval_return"])]
        return evals[-1] if evals else math.nan

    @property
    def last(self) -> dict[str, float]:
        return self.rows[-1]

    @property
    def steps_per_s(self) -> float:
        return self.last["env_steps"] / self.last["wall_s"] if self.last["wall_s"] > 0 else math.nan

    @property
    def planning_hz(self) -> float:
        values = [r["planning_hz"] for r in self.rows if not math.isnan(r["planning_hz"])]
        return float(np.mean(values)) if values else math.nan


def collect(bench: Path) -> dict[tuple[str, str], list[RunSummary]]:
    """Every run with at least one episode of metrics, by (task, agent), seeds in order."""
    runs: dict[tuple[str, str], list[RunSummary]] = {}
    for task in KNOWN_TASKS:
        for agent in AGENTS:
            folder = bench / task / agent
            if not folder.is_dir():
                continue
            seeds = sorted(
                (int(p.name[4:]), p) for p in folder.iterdir() if p.name.startswith("seed") and p.name[4:].isdigit()
            )
            for seed, path in seeds:
                if (path / "metrics.csv").exists():
                    rows = read_metrics(path / "metrics.csv")
                    if rows:
                        summary = RunSummary(task, agent, seed, path, rows, (path / "done.json").exists())
                        runs.setdefault((task, agent), []).append(summary)
    return runs


# Two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom (the normal's 1.96 beyond).
# fmt: off
_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
    2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)
# fmt: on


def confidence_interval(values: list[float]) -> tuple[float, float]:
    """The 95 % Student-t interval of the mean over seeds (NaN for fewer than 2 values)."""
    n = len(values)
    if n < 2:
        return math.nan, math.nan
    t = _T975[n - 2] if n - 1 <= len(_T975) else 1.96
    mean, half = float(np.mean(values)), t * float(np.std(values, ddof=1)) / math.sqrt(n)
    return mean - half, mean + half


def _stat(values: list[float], fmt: str, scale: float = 1.0) -> str:
    """Mean ± std over seeds (ddof = 1), and the 95 % interval of the mean from 3 seeds on."""
    finite = [v * scale for v in values if not math.isnan(v)]
    if not finite:
        return "—"
    text = format(np.mean(finite), fmt)
    if len(finite) > 1:
        text += " ± " + format(np.std(finite, ddof=1), fmt)
    if len(finite) >= 3:
        lo, hi = confidence_interval(finite)
        text += f" [{lo:{fmt}}, {hi:{fmt}}]"
    return text


def _per_seed(values: list[float], fmt: str) -> str:
    """The mean over seeds, then each seed's value: for a return whose spread over 2-3 seeds (one seed that
    reaches the target, two that do not) makes a t interval say nothing ([-5.5, 8.8] for returns in 0-10)."""
    finite = [v for v in values if not math.isnan(v)]
    if not finite:
        return "—"
    text = format(np.mean(finite), fmt)
    if len(values) > 1:
        text += " (" + " / ".join("—" if math.isnan(v) else format(v, fmt) for v in values) + ")"
    return text


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's score interval of a binomial rate (95 % for z = 1.96): within [0, 1] even at 0 or n successes,
    where the Student-t interval of a mean over 2-3 seeds can go below 0 (NaN for no trials)."""
    if trials <= 0:
        return math.nan, math.nan
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return max(0.0, centre - half), min(1.0, centre + half)


def _pooled_rate(counts: list[tuple[int, int]]) -> str:
    """A success rate pooled over the seeds' episodes (successes, episodes per seed) with its Wilson interval,
    then each seed's rate."""
    k, n = sum(c[0] for c in counts), sum(c[1] for c in counts)
    if n == 0:
        return "—"
    text = f"{k / n:.2f}"
    if len(counts) > 1:
        lo, hi = wilson_interval(k, n)
        text += f" [{lo:.2f}, {hi:.2f}] (" + " / ".join(f"{a / b:.2f}" if b else "—" for a, b in counts) + ")"
    return text


def _first_success(runs: list[RunSummary]) -> str:
    values = [r.first_success for r in runs]
    reached = [v for v in values if not math.isnan(v)]
    if not reached:
        # Seeds of a run under way may have trained different numbers of episodes: name the range.
        lengths = sorted({len(r.rows) for r in runs})
        span = f"{lengths[0]}–{lengths[-1]}" if len(lengths) > 1 else f"{lengths[0]}"
        return f"never in {span} (0/{len(runs)})"
    return f"{_stat(reached, '.0f')} ({len(reached)}/{len(runs)})"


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
                    _first_success(group),
                    _pooled_rate([r.late_successes for r in group]),
                    _per_seed([r.final_eval_return for r in group], ".3f"),
                    _stat([r.last["coverage"] for r in group], ".1f", 100.0),
                    _stat([r.rows[common - 1]["coverage"] for r in group], ".1f", 100.0),
                    _stat([r.last["max_height"] for r in group], ".3f"),
                    _stat([r.steps_per_s for r in group], ".1f"),
                    _stat([r.planning_hz for r in group], ".2f"),
                    _stat([r.last["wall_s"] for r in group], ".2f", 1 / 60),
                ]
            )
            + " |"
        )
    return header + "\n".join(lines) + "\n"


def _curves(
    runs: dict[tuple[str, str], list[RunSummary]],
    key: str,
    ylabel: str,
    path: Path,
    scale: float = 1.0,
    against_steps: bool = False,
    symlog: bool = False,
    zone: bool = False,
) -> bool:
    """Mean ± std over seeds of ``key`` against training episodes (or env steps), one panel per task;
    ``zone`` shades the target zone's band of ball heights."""
    import matplotlib.pyplot as plt

    tasks = [t for t in KNOWN_TASKS if any(k[0] == t for k in runs)]
    fig, axes = plt.subplots(1, len(tasks), figsize=(6 * len(tasks), 4), squeeze=False)
    drawn = False
    for ax, task in zip(axes[0], tasks, strict=True):
        for agent in AGENTS:
            group = runs.get((task, agent))
            if not group or key not in group[0].rows[0]:
                continue
            length = min(len(r.rows) for r in group)
            x_all = (
                np.array([group[0].rows[i]["env_steps"] for i in range(length)])
                if against_steps
                else np.arange(1, length + 1)
            )
            values = scale * np.array([[r.rows[i].get(key, math.nan) for i in range(length)] for r in group])
            keep = ~np.isnan(values).any(axis=0)
            if not keep.any():
                continue
            mean, std = values[:, keep].mean(axis=0), values[:, keep].std(axis=0, ddof=1 if len(group) > 1 else 0)
            x = x_all[keep]
            marker = "." if len(x) <= 60 else None
            ax.plot(x, mean, color=COLORS[agent], label=_labelled(agent, len(group)), marker=marker)
            ax.fill_between(x, mean - std, mean + std, color=COLORS[agent], alpha=0.25)
            drawn = True
        if zone:
            target = _layout(task).target
            ax.axhspan(target.y0, target.y1, color="red", alpha=0.12, label="target zone")
        ax.set_title(task)
        ax.set_xlabel("env steps" if against_steps else "training episodes")
        ax.set_ylabel(ylabel)
        low, high = ax.get_ylim()
        if symlog and not (0 < low and high < 10 * low):  # within one decade a log axis would show no tick
            ax.set_yscale("symlog")
        _grid_and_legend(ax)
    _save(fig, path)
    return drawn


def _grid_and_legend(ax: Any) -> None:
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _labelled(agent: str, seeds: int) -> str:
    """A curve's legend entry: the agent and how many seeds its curve is over."""
    return f"{LABELS[agent]} ({seeds} seed{'s' if seeds != 1 else ''})"


def evaluation_points(run: RunSummary) -> dict[str, list[float]]:
    """Every evaluation of a run: the training episodes and env steps before it, its mean return and success
    rate; the evaluation after the last episode (``final_eval.json``) last, when the run has one."""
    points: dict[str, list[float]] = {"episodes": [], "env_steps": [], "eval_return": [], "eval_success": []}
    steps_before = 0.0
    for row in run.rows:
        if not math.isnan(row["eval_return"]):  # it ran before this row's episode was trained
            points["episodes"].append(row["episode"])
            points["env_steps"].append(steps_before)
            points["eval_return"].append(row["eval_return"])
            points["eval_success"].append(row["eval_success"])
        steps_before = row["env_steps"]
    final = run.final_evaluation
    if final is not None:
        points["episodes"].append(len(run.rows))
        points["env_steps"].append(steps_before)
        points["eval_return"].append(final["eval_return"])
        points["eval_success"].append(final["eval_success"])
    return points


def _evaluation_figure(runs: Runs, path: Path) -> bool:
    """The paper's Fig. 3: evaluation return and success rate against training episodes and env steps, the
    mean over seeds with its 95 % Student-t interval (from 2 seeds on), every agent in each panel, a row per
    task. Seeds are compared at the evaluations they all have."""
    import matplotlib.pyplot as plt

    tasks = [t for t in KNOWN_TASKS if any(k[0] == t for k in runs)]
    panels = [(key, axis) for key in ("eval_return", "eval_success") for axis in ("episodes", "env_steps")]
    fig, axes = plt.subplots(len(tasks), 4, figsize=(20, 4 * len(tasks)), squeeze=False)
    drawn = False
    for row_axes, task in zip(axes, tasks, strict=True):
        for agent in AGENTS:
            group = runs.get((task, agent))
            if not group:
                continue
            seeds = [evaluation_points(r) for r in group]
            common = sorted(set.intersection(*(set(p["episodes"]) for p in seeds)))
            if not common:
                continue
            drawn = True
            for ax, (key, axis) in zip(row_axes, panels, strict=True):
                at = [[p[key][p["episodes"].index(e)] for e in common] for p in seeds]
                x = np.mean([[p[axis][p["episodes"].index(e)] for e in common] for p in seeds], axis=0)
                values = np.array(at)
                mean = values.mean(axis=0)
                label = f"{LABELS[agent]} ({len(group)} seed{'s' if len(group) > 1 else ''})"
                ax.plot(x, mean, color=COLORS[agent], label=label, marker="." if len(x) <= 60 else None)
                if len(group) > 1:
                    bands = np.array([confidence_interval(list(values[:, i])) for i in range(len(common))])
                    ax.fill_between(x, bands[:, 0], bands[:, 1], color=COLORS[agent], alpha=0.2)
        for ax, (key, axis) in zip(row_axes, panels, strict=True):
            ax.set_title(f"{task}: {'return' if key == 'eval_return' else 'success rate'}", fontsize=10)
            ax.set_xlabel("training episodes" if axis == "episodes" else "env steps")
            ax.set_ylabel("evaluation return" if key == "eval_return" else "evaluation success rate")
            if key == "eval_success":
                ax.set_ylim(-0.05, 1.05)
            _grid_and_legend(ax)
    _save(fig, path)
    return drawn


def seed_table(task: str, runs: dict[tuple[str, str], list[RunSummary]], bench: Path | None = None) -> str:
    """Per seed: the first successful episode, how many evaluations had a success, and coverage and highest
    ball at fixed episode counts and at the longest run's last episode."""
    longest = max(len(r.rows) for (t, _), group in runs.items() if t == task for r in group)
    marks = [m for m in (40, 100, 200, 300, 500, 1000, 2000, 3000, 5000, 10000) if m < longest] + [longest]
    holes = bool(_hole_rows(task))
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
    rows = _hole_rows(task)
    names = [f"above y = {y:+.3f} m" for y in rows] + (["fell into a hole"] if rows else [])
    header = "| after N | agent | episodes | seeds there | seeds with a success | successes | coverage (%) | "
    header += "active inference ÷ it |" + "".join(f" {n} (episodes, fraction) |" for n in names)
    header += " active inference ÷ it (upper row) |" if rows else ""
    lines = [header, "|" + "---|" * (header.count("|") - 1)]

    def measured(group: list[RunSummary], episodes: int) -> dict[str, Any]:
        there = [r for r in group if len(r.rows) >= episodes]
        counts, recorded = [0] * len(names), 0
        for run in there if rows else []:
            index, flags, _ = _hole_flags(run, len(rows), episodes)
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
            coverage = _per_seed(m["coverage"], ".1f")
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


def _hole_rows(task: str) -> tuple[float, ...]:
    from baselines.coverage import hole_rows

    return hole_rows(_layout(task))


def _falls(run: RunSummary) -> str:
    """In how many of a run's episodes the ball fell into a hole, of those that recorded it, and the median
    step of the fall ("—" for a run recorded before the column existed)."""
    index, _, trapped = _hole_flags(run, 0)
    if not len(index):
        return "—"
    steps = trapped[~np.isnan(trapped)]
    return f"{len(steps)} of {len(index)}" + (f", step {np.median(steps):.0f}" if len(steps) else "")


def _hole_flags(run: RunSummary, rows: int, episodes: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of a run's first ``episodes`` episodes (all by default), those that recorded the holes' columns: their
    indices; per episode, whether the ball got above each of the task's ``rows`` rows of holes and whether it
    fell into one (episodes x (rows + 1) booleans); and the step of the fall (NaN where it did not fall)."""
    taken = run.rows[:episodes]
    passed = np.array([r.get("hole_rows_passed", math.nan) for r in taken], dtype=float)
    trapped = np.array([r.get("trapped_step", math.nan) for r in taken], dtype=float)
    valid = ~np.isnan(passed)
    columns = [passed[valid] >= k + 1 for k in range(rows)] + [~np.isnan(trapped[valid])]
    return np.flatnonzero(valid), np.stack(columns, axis=1), trapped[valid]


def _layout(task: str) -> Any:
    """The task's ``tilted_envs.TableLayout`` (holes, target zone, accessible area)."""
    import gymnasium as gym

    import tilted_envs  # noqa: F401

    env = gym.make(task)
    layout = getattr(env.unwrapped, "layout")  # noqa: B009  (a TiltedPushingEnv: Env does not declare it)
    env.close()
    return layout


def _outlines(task: str, cells: int) -> tuple[list[tuple[Any, str]], Callable[[float, float], tuple[float, float]]]:
    """The task's holes (white) and target zone (red) as rectangles in grid-cell coordinates."""
    layout = _layout(task)
    hx, hy = layout.accessible_half_extents

    def cell(x: float, y: float) -> tuple[float, float]:
        return (x + hx) / (2 * hx) * cells - 0.5, (y + hy) / (2 * hy) * cells - 0.5

    return [(r, "white") for r in layout.holes] + [(layout.target, "red")], cell


def _visits(task: str, runs: dict[tuple[str, str], list[RunSummary]], path: Path) -> bool:
    """Seed 0's cumulative visitation maps at its saved points, one row per agent; uphill at the top."""
    rows = [
        (LABELS[agent], [(f"episode {e}", counts) for e, counts in maps])
        for agent in AGENTS
        if (maps := _visit_maps(runs.get((task, agent), [])))
    ]
    return _draw_visits(task, rows, f"{task}: cumulative ball visitation, seed 0", path)


def _visits_by_seed(task: str, runs: dict[tuple[str, str], list[RunSummary]], path: Path) -> bool:
    """Every seed's latest cumulative visitation map, one row per agent: whether seed 0 is typical."""
    rows = []
    for agent in AGENTS:
        latest = [
            (f"seed {run.seed}, episode {maps[-1][0]}", maps[-1][1])
            for run in runs.get((task, agent), [])
            if (maps := _visit_maps([run]))
        ]
        if latest:
            rows.append((LABELS[agent], latest))
    return _draw_visits(task, rows, f"{task}: cumulative ball visitation, every seed at its latest map", path)


def _draw_visits(task: str, rows: list[tuple[str, list[tuple[str, np.ndarray]]]], title: str, path: Path) -> bool:
    """A grid of visitation maps: one row per (label, [(panel title, counts)]), the task's holes and target
    drawn; False (nothing drawn) without maps."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    if not rows:
        return False
    cols = max(len(maps) for _, maps in rows)
    cells = rows[0][1][0][1].shape[0]
    rects, cell = _outlines(task, cells)
    fig, axes = plt.subplots(len(rows), cols, figsize=(max(2.2 * cols, 5.0), 2.6 * len(rows)), squeeze=False)
    for r, (label, maps) in enumerate(rows):
        for c in range(cols):
            ax = axes[r][c]
            ax.set_xticks([])
            ax.set_yticks([])
            if c >= len(maps):
                ax.axis("off")
                continue
            name, counts = maps[c]
            # Row 0 of the grid is the bottom of the table: origin="lower" puts uphill at the top.
            image = ax.imshow(
                np.where(counts > 0, counts, np.nan),
                origin="lower",
                norm=LogNorm(vmin=1, vmax=max(2.0, counts.max())),
                cmap="viridis",
                aspect=1.15,
            )
            ax.set_facecolor("black")
            for rect, color in rects:
                (x0, y0), (x1, y1) = cell(rect.x0, rect.y0), cell(rect.x1, rect.y1)
                ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor=color, lw=0.8))
            ax.set_title(name, fontsize=8)
            bar = fig.colorbar(image, ax=ax, fraction=0.046, pad=0.02)
            bar.ax.tick_params(labelsize=6)
            if c == 0:
                ax.set_ylabel(label, fontsize=9)
    fig.suptitle(f"{title}\n(log counts; uphill at the top; target red, holes white)", fontsize=9)
    _save(fig, path)
    return True


def _visit_maps(group: list[RunSummary]) -> list[tuple[int, np.ndarray]]:
    """Seed 0's cumulative visitation counts at its saved snapshots, then at its latest checkpoint when that
    is later than the last snapshot (a run under way): (episodes, counts) pairs, oldest first."""
    if not group:
        return []
    folder = group[0].folder
    maps = [
        (int(f.stem.split("_")[1]), np.load(f).astype(float))
        for f in sorted((folder / "visits").glob("episode_*.npy"))
        if ".tmp" not in f.name
    ]
    checkpoint = find_checkpoint(folder)
    if checkpoint is not None:
        state = load_checkpoint(checkpoint / RUN_STATE, "a run's")
        episodes = int(state["episode"]) + 1
        if "grid" in state and (not maps or episodes > maps[-1][0]):
            maps.append((episodes, np.asarray(state["grid"]["counts"], dtype=float)))
    return maps


def identical_across_tasks(runs: dict[tuple[str, str], list[RunSummary]]) -> list[str]:
    """Agents whose runs gave the same metrics (timings aside) on every task, seed by seed."""
    same = []
    for agent in AGENTS:
        groups = [runs[(task, agent)] for task in KNOWN_TASKS if (task, agent) in runs]
        if len(groups) < 2 or not all(groups) or len({len(g) for g in groups}) > 1:
            continue

        def key(run: RunSummary) -> list[list[float | None]]:
            fields = [k for k in run.rows[0] if k not in TIMING_FIELDS]
            return [[None if math.isnan(r[k]) else r[k] for k in fields] for r in run.rows]

        if all(key(a) == key(b) for a, *others in zip(*groups, strict=True) for b in others):
            same.append(agent)
    return same


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    names = ("tilted-envs", "ai-agent", "baselines", "torch", "gymnasium", "mujoco", "stable_baselines3", "numpy")
    found = []
    for name in names:
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            continue
    return ", ".join(found)


def _settings(bench: Path, runs: dict[tuple[str, str], list[RunSummary]]) -> list[str]:
    """The bench's recorded settings and each agent's resolved hyperparameters (seed 0's config.json)."""
    lines = ["## Settings", ""]
    recorded = bench / "bench.json"
    if recorded.exists():
        lines += ["<details><summary>bench settings (bench.json)</summary>", "", "```json"]
        lines += [recorded.read_text().strip(), "```", "", "</details>", ""]
    shown: set[str] = set()
    for (_, agent), group in runs.items():
        config = group[0].folder / "config.json"
        if agent in shown or not config.exists():
            continue
        shown.add(agent)
        hyper = json.loads(config.read_text()).get("agent_config", {})
        lines += [f"<details><summary>{LABELS[agent]}: hyperparameters</summary>", "", "```json"]
        lines += [json.dumps(hyper, indent=2, sort_keys=True), "```", "", "</details>", ""]
    return lines


Runs = dict[tuple[str, str], list[RunSummary]]
"""The bench's runs by (task, agent), as ``collect`` finds them."""


def write_report(bench: Path, title: str = "", command: str = "", failures: dict[str, str] | None = None) -> Path:
    """Write ``bench/report.md`` and ``bench/figures/*.png``; returns the report's path.

    The report's sections, in order: the header (machine, commit, command) and how to read the tables,
    one table per task, the curves, what the MPC agents see, where the ball went, the GIFs, the settings
    and the failed runs; each is one function below.
    """
    import matplotlib

    matplotlib.use("Agg")
    runs = collect(bench)
    figures = bench / "figures"
    figures.mkdir(exist_ok=True)
    lines = _header(bench, title, command, runs)
    lines += _notes_section(bench)
    lines += _identical_note(runs)
    if not runs:
        lines.append("No run has written any metrics yet.")
    lines += _task_tables(bench, runs)
    if runs:
        lines += _curve_section(runs, figures)
        lines += _diagnostics_section(runs, figures)
        lines += _visits_section(runs, figures)
        lines += _holes_section(runs, figures)
        lines += _information_map_section(bench, runs)
        lines += _gif_section(bench, runs)
        lines += _settings(bench, runs)
        lines += _segments_section(bench, runs)
    lines += _failures_section(failures or {})
    path = bench / "report.md"
    atomic_write_text(path, wrap_prose("\n".join(lines)) + "\n")
    return path


PROSE_WIDTH = 110
"""The report's paragraphs are wrapped at this width (tables, headings, images and code stay as they are)."""


def wrap_prose(text: str, width: int = PROSE_WIDTH) -> str:
    """Wrap the paragraphs and list items of a Markdown text at ``width``, leaving tables, headings, images,
    HTML and fenced code alone: the text renders the same and reads in an editor. Words (links, paths) are
    never broken."""
    out: list[str] = []
    fenced = False
    for line in text.split("\n"):
        if line.startswith("```"):
            fenced = not fenced
        if fenced or line.startswith("```") or len(line) <= width or line.lstrip()[:1] in ("|", "#", "!", "<"):
            out.append(line)
            continue
        indent = len(line) - len(line.lstrip())
        bullet = line.lstrip()[:2] if line.lstrip()[:2] in ("- ", "* ") else ""
        out.append(
            textwrap.fill(
                line.strip(),
                width,
                initial_indent=" " * indent,
                subsequent_indent=" " * (indent + len(bullet)),
                break_long_words=False,
                break_on_hyphens=False,
            )
        )
    return "\n".join(out)


_READING = (
    "Mean ± std over seeds. *Success*: the ball was in the target zone at some step of a training episode. "
    "*Final eval return*: the mean return of the evaluation episodes after the last training episode "
    "(information term off / deterministic SAC policy; a run cut short: its last evaluation), the mean over "
    "seeds and then each seed's in (parentheses). "
    "*Coverage*: fraction of the 50 × 50 grid over the table's accessible area the ball ever visited in "
    "training. *Max ball height*: the highest ball y (table frame; the target zone spans 0.135–0.185 m). "
    "*env steps/s*: training env steps over the run's wall time (planning, fitting and evaluations included). "
    "From 3 seeds on, [brackets] give the 95 % Student-t interval of the mean over seeds (rliable's "
    "bootstrap intervals and IQM, Agarwal et al. 2021, aggregate over many runs and tasks; with 2-3 seeds "
    "per task a bootstrap over seeds only resamples those few values, so the plain t interval is stated). "
    "*Success, last 10 %* is a rate: pooled over the seeds' episodes, with Wilson's 95 % score interval in "
    "[brackets] (it stays within [0, 1]), then each seed's rate in (parentheses). "
    "Every run's TensorBoard logs are in its `tensorboard/` folder (`tensorboard --logdir` the bench folder). "
    "*model_loss* in the metrics is the members' Gaussian negative log-likelihood with their fixed std σ "
    "(`model.fixed_std`, normalized units; *Settings*): with the presets' σ = 0.001 an error of 0.01 costs 50 "
    "nats per dimension and the loss is of order 10^6-10^7; it scales as 1 / σ², so with the `long` bench's "
    "σ = 0.03 it is of order 10^3-10^4."
)
"""How to read the tables: the paragraph under the report's header."""


def _header(bench: Path, title: str, command: str, runs: Runs | None = None) -> list[str]:
    """The title, where and from what code the report was written, the commands that trained the runs, how
    to read it."""
    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    lines = [f"# Bench report{': ' + title if title else ''}", ""]
    lines.append(f"Written {now} on {platform.node()} ({platform.processor() or platform.machine()}, ")
    lines[-1] += f"{available_cores()} cores, Python {platform.python_version()}), code at commit {code_commit()}; "
    lines[-1] += f"{_versions()}. Each agent's hyperparameters are under *Settings* at the end."
    recorded = bench / "command.txt"
    if not command and recorded.exists():
        command = recorded.read_text().strip()
    trained, unrecorded = _segment_commands(runs or {})
    if trained:
        lines += ["", "Commands that trained the runs (each segment's is under *Segments*):", ""]
        lines += [f"- `{relative_command(c)}`" for c in trained]
    if unrecorded and command:
        last = relative_command(command)
        lines += ["", f"Segments recorded before commands were: not recorded; the folder's last command: `{last}`"]
    elif command and not trained:
        lines += ["", f"Command: `{relative_command(command)}`"]
    return [*lines, "", _READING, ""]


def _segment_commands(runs: Runs) -> tuple[list[str], bool]:
    """The distinct commands the runs' segments record, in the order they first started, and whether some
    segment records none (it was trained before segments recorded their command)."""
    segments = [s for group in runs.values() for run in group for s in read_segments(run.folder)]
    segments.sort(key=lambda s: s["started"])
    commands = list(dict.fromkeys(s["command"] for s in segments if s.get("command")))
    return commands, any(not s.get("command") for s in segments)


NOTES = "notes.md"
"""A bench folder's own text (what its results show, written by whoever ran it), put under the header."""


def _notes_section(bench: Path) -> list[str]:
    """The bench folder's ``notes.md`` verbatim, under its own headings; empty without one."""
    path = bench / NOTES
    return [path.read_text().rstrip(), ""] if path.exists() else []


def _identical_note(runs: Runs) -> list[str]:
    """A note for each agent whose runs came out identical on both tasks (so that no one takes it for a bug)."""
    lines: list[str] = []
    for agent in identical_across_tasks(runs):
        lines += [
            f"*{LABELS[agent]}: its runs are identical on both tasks* (same seeds, and the same physics until "
            "the ball reaches a hole, which it never did): not a bug of the report.",
            "",
        ]
    return lines


def _task_tables(bench: Path, runs: Runs) -> list[str]:
    """One section per task that has runs: the table over seeds, then the one per seed."""
    lines: list[str] = []
    for task in KNOWN_TASKS:
        if any(k[0] == task for k in runs):
            lines += [f"## {task}", "", table(task, runs), "", "Per seed:", "", seed_table(task, runs, bench)]
            factor = _sac_episode_factor(bench)
            lines += [_PROGRESS.format(factor=factor), "", progress_table(task, runs, factor)]
    return lines


_PROGRESS = (
    "At the same training progress: after N episodes of the MPC agents and N × {factor} of SAC's and SAC + "
    "HER's (the bench's `sac_episode_factor`), over the seeds that got there. Coverage: the mean over those "
    "seeds, then each seed's in (parentheses). On a task with holes, the training episodes in which the ball "
    "got above each row of holes (their top edges) and in which it fell into one, counted over those seeds' "
    "first N episodes (SAC's: N × {factor}, so a count of theirs comes from {factor}x as many episodes); the "
    "ratios divide active inference's mean coverage and its count above the upper row by the agent's."
)


def _sac_episode_factor(bench: Path) -> int:
    """The bench's ``sac_episode_factor`` from its ``bench.json`` (1 where the folder records none)."""
    recorded = bench / "bench.json"
    if not recorded.exists():
        return 1
    return int(json.loads(recorded.read_text()).get("sac_episode_factor", 1))


def _curve_section(runs: Runs, figures: Path) -> list[str]:
    """The learning curves (evaluation return, coverage, highest ball, training return), drawn and linked."""
    _evaluation_figure(runs, figures / "evaluation.png")
    _curves(runs, "coverage", "coverage of the table (%)", figures / "coverage.png", scale=100.0)
    _curves(runs, "coverage", "coverage (%)", figures / "coverage_steps.png", scale=100.0, against_steps=True)
    _curves(runs, "max_height", "highest ball y so far (m)", figures / "max_height.png", zone=True)
    _curves(runs, "max_height", "highest ball y (m)", figures / "max_height_steps.png", against_steps=True, zone=True)
    _curves(runs, "return", "training return", figures / "train_return.png")
    _successes_figure(runs, figures / "successes.png")
    lines = ["## Curves", "", "Evaluation return and success rate (the information term off, the deterministic SAC "]
    lines[-1] += "policy) against training episodes and env steps: the mean over seeds and its 95 % Student-t "
    lines[-1] += "interval, at the evaluations every seed has (the last point, where a run has finished, is the "
    lines[-1] += "evaluation after its last episode). The other curves: mean ± std over seeds; the red band is "
    lines[-1] += "the target zone's heights."
    lines += ["", "![evaluation return and success](figures/evaluation.png)", ""]
    lines += ["![coverage](figures/coverage.png)", "", "![coverage over env steps](figures/coverage_steps.png)", ""]
    lines += ["![highest ball](figures/max_height.png)", ""]
    lines += ["![highest ball over env steps](figures/max_height_steps.png)", ""]
    lines += ["![training return](figures/train_return.png)", ""]
    lines += ["Training episodes that reached the target, counted over the run, one line per seed:", ""]
    lines += ["![successes per seed](figures/successes.png)", ""]
    return lines


def _successes_figure(runs: Runs, path: Path) -> None:
    """Cumulative training successes against training episodes, one line per seed, one panel per task."""
    import matplotlib.pyplot as plt

    tasks = [t for t in KNOWN_TASKS if any(k[0] == t for k in runs)]
    fig, axes = plt.subplots(1, len(tasks), figsize=(6 * len(tasks), 4), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        for agent in AGENTS:
            for k, run in enumerate(runs.get((task, agent), [])):
                counts = np.cumsum([r["success"] > 0 for r in run.rows])
                label = _labelled(agent, len(runs[(task, agent)])) if k == 0 else None
                ax.plot(np.arange(1, len(counts) + 1), counts, color=COLORS[agent], alpha=0.8, label=label)
        ax.set_title(task)
        ax.set_xlabel("training episodes")
        ax.set_ylabel("training successes so far")
        _grid_and_legend(ax)
    _save(fig, path)


_DIAGNOSTICS = [
    ("information_gain_first", "information gain of the first plan (nats)", True),
    ("saturated_fraction", "entries at the clamp (fraction)", False),
    ("value_spread", "std of the last CEM iteration's values", True),
    ("model_error_horizon_m", "open-loop ball error over the horizon (m)", False),
    ("model_error_1step_m", "one-step ball error (m)", False),
]
"""The MPC agents' per-episode diagnostics the report draws: (metrics column, axis label, symlog axis)."""


def _diagnostics_section(runs: Runs, figures: Path) -> list[str]:
    """The MPC agents' diagnostics (information gain, clamping, CEM spread, model error); empty without any."""
    drawn = [
        (key, label)
        for key, label, symlog in _DIAGNOSTICS
        if _curves(runs, key, label, figures / f"{key}.png", symlog=symlog)
    ]
    if not drawn:
        return []
    lines = [
        "## What the MPC agents see",
        "",
        "Per training episode: the information gain of the executed plan at the episode's first step (where "
        "the within-episode posterior is still uniform), the fraction of the information term's per-step, "
        "per-dimension entries at the clamp, the spread of the last CEM iteration's candidate values, and "
        "the model's error in the ball position on the episode before it was trained on (one step, and open "
        "loop over the planning horizon).",
        "",
    ]
    return lines + [line for key, label in drawn for line in (f"![{label}](figures/{key}.png)", "")]


def _visits_section(runs: Runs, figures: Path) -> list[str]:
    """The visitation maps of each task, drawn and linked."""
    lines = ["## Where the ball went", ""]
    for task in KNOWN_TASKS:
        if _visits(task, runs, figures / f"visits_{task}.png"):
            lines += [f"![{task} visitation](figures/visits_{task}.png)", ""]
        if _visits_by_seed(task, runs, figures / f"visits_seeds_{task}.png"):
            lines += [f"![{task} visitation, every seed](figures/visits_seeds_{task}.png)", ""]
    return lines


def _binned_fractions(
    flags: list[tuple[np.ndarray, np.ndarray]], episodes: int, bin_episodes: int
) -> tuple[list[float], list[float]]:
    """Per bin of ``bin_episodes`` over the first ``episodes`` episodes (the last bin may be shorter): its centre
    and the fraction of the seeds' episodes in it whose flag is set; ``flags`` holds each seed's (episode
    indices, flags). Cut at the episodes every seed has, as the other curves are, so that every point is over
    all the seeds the legend counts."""
    edges = np.append(np.arange(0, episodes, bin_episodes), episodes)
    centres, fractions = [], []
    for lo, hi in itertools.pairwise(edges):
        hits = [flag[(index >= lo) & (index < hi)] for index, flag in flags]
        n = sum(len(h) for h in hits)
        if n:
            centres.append(0.5 * (lo + hi))
            fractions.append(sum(int(h.sum()) for h in hits) / n)
    return centres, fractions


def _holes_section(runs: Runs, figures: Path, bin_episodes: int = 50) -> list[str]:
    """For a task with holes: per agent, the fraction of episodes in which the ball got above each row of
    holes and in which it fell into one, over training (pooled over seeds, per ``bin_episodes``, up to the
    episodes every seed has), and a table of the same over the whole run with the median step of the fall;
    empty where no run has those columns."""
    import matplotlib.pyplot as plt

    lines: list[str] = []
    for task in KNOWN_TASKS:
        groups = {a: runs.get((task, a), []) for a in AGENTS}
        groups = {
            a: g
            for a, g in groups.items()
            if g and any(not math.isnan(r.get("hole_rows_passed", math.nan)) for run in g for r in run.rows)
        }
        rows = _hole_rows(task) if groups else ()  # (making a task's env only where it has runs)
        if not rows:
            continue
        panels = [f"above the row at y = {y:+.3f} m" for y in rows] + ["fell into a hole"]
        fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.8), squeeze=False)
        table = [
            "| agent | episodes | seeds | " + " | ".join(panels) + " | median step of the fall |",
            "|---|---|---|" + "---|" * (len(panels) + 1),
        ]
        for agent, group in groups.items():
            flags = [_hole_flags(run, len(rows)) for run in group]  # per run: episodes x panels
            shortest = min(len(run.rows) for run in group)
            for p, ax in enumerate(axes[0]):
                centres, fractions = _binned_fractions([(f[0], f[1][:, p]) for f in flags], shortest, bin_episodes)
                ax.plot(
                    centres,
                    fractions,
                    color=COLORS[agent],
                    marker="o",
                    ms=3,
                    label=_labelled(agent, len(group)),
                )
            episodes = sum(len(f[0]) for f in flags)
            overall = [sum(int(f[1][:, p].sum()) for f in flags) / max(1, episodes) for p in range(len(panels))]
            falls = np.concatenate([f[2][~np.isnan(f[2])] for f in flags]) if flags else np.array([])
            median = f"{np.median(falls):.0f}" if len(falls) else "—"
            table.append(
                f"| {LABELS[agent]} | {episodes} | {len(group)} | "
                + " | ".join(f"{v:.3f}" for v in overall)
                + f" | {median} |"
            )
        for ax, title in zip(axes[0], panels, strict=True):
            ax.set_title(f"{task}: ball {title}", fontsize=9)
            ax.set_xlabel("training episodes")
            ax.set_ylabel(f"fraction of episodes (per {bin_episodes})")
            ax.set_ylim(-0.02, 1.02)
            _grid_and_legend(ax)
        name = f"holes_{task}.png"
        _save(fig, figures / name)
        lines += [
            f"### {task}: the ball and the holes",
            "",
            "Per agent, pooled over its seeds: the fraction of training episodes in which the ball got above "
            "each row of holes (their top edges; the wall pits, which reach the top, form no row) and in which "
            "it fell into a hole, with the median step of the fall (counted from 1).",
            "",
            *table,
            "",
            f"![{task}: the ball and the holes](figures/{name})",
            "",
        ]
    return lines


def _information_map_section(bench: Path, runs: Runs) -> list[str]:
    """The MPC runs' information maps (``maps/episode_N/``, made at the episodes ``information_maps`` names): a
    table of their summaries per seed and episode, and seed 0's figures; empty where no run made any."""
    rows, figures = [], []
    for (task, agent), group in runs.items():
        for run in group:
            for folder in sorted(run.folder.glob("maps/episode_*")):
                summary_path = folder / "information_map.json"
                if not summary_path.exists():
                    continue
                m = json.loads(summary_path.read_text())
                rows.append(
                    f"| {task} | {LABELS[agent]} | {run.folder.name.removeprefix('seed')} | {int(m['episodes'])} | "
                    f"{m['information_gain_start_row']:.4g} | {m['information_gain_never_visited']:.4g} | "
                    f"{int(m['never_visited_cells'])} | {m['ratio_never_to_start']:.2f} | "
                    f"{m['spearman_visits_information']:+.2f} |"
                )
                if run.folder.name == "seed0" and (folder / "information_map.png").exists():
                    figures += [
                        f"![{task} {agent} {folder.name}]({(folder / 'information_map.png').relative_to(bench)})",
                        "",
                    ]
    if not rows:
        return []
    lines = ["## Where the agent expects information", ""]
    lines.append(
        "From a grid of ball starts over the table (every 5 cm), the information gain of the plan the agent "
        "chooses with the information term on (`python -m baselines.information_map`): its mean in the start "
        "row, in the cells the ball had never visited, their ratio, and Spearman's rank correlation between "
        "visits and information gain over the grid (below 0: more information expected where the ball has "
        "been less). On the Maze the starts that lie on a hole are left out."
    )
    header = "| task | agent | seed | after episodes | start row (nats) | never visited (nats) | never-visited cells "
    header += "| ratio | rank correlation |"
    lines += ["", header, "|---|---|---|---|---|---|---|---|---|", *rows, "", *figures]
    return lines


def _gif_section(bench: Path, runs: Runs) -> list[str]:
    """A table of the end-of-training GIFs (seed 0 of each task and agent); empty without any."""
    gifs = [
        (task, agent, group[0].folder / "eval.gif")
        for (task, agent), group in runs.items()
        if (group[0].folder / "eval.gif").exists()
    ]
    if not gifs:
        return []
    lines = ["## One evaluation episode per agent at the end of training (seed 0)", ""]
    lines += ["| task | agent | episode |", "|---|---|---|"]
    lines += [f"| {task} | {LABELS[agent]} | ![{agent}]({gif.relative_to(bench)}) |" for task, agent, gif in gifs]
    return [*lines, ""]


def _segments_section(bench: Path, runs: Runs) -> list[str]:
    """Which code trained which episodes of each run (its ``segments.json``); empty if no run records any."""
    rows = []
    for group in runs.values():
        for run in group:
            segments = read_segments(run.folder)
            ends = [s["from_episode"] for s in segments[1:]] + [len(run.rows)]
            name = run.folder.relative_to(bench)
            rows += [
                f"| {name} | {_span(s['from_episode'], end)} | {s['commit']} | {s['started']} | "
                + (f"`{relative_command(s['command'])}`" if s.get("command") else "not recorded")
                + " |"
                for s, end in zip(segments, ends, strict=True)
            ]
    if not rows:
        return []
    lines = ["## Segments", "", "Each start or resume of a run, with the commit of its code, and the training "]
    lines[-1] += "episodes (1-based) it contributed: up to the next segment's start (episodes after the last "
    lines[-1] += "checkpoint of a machine that stopped are trained again by the next segment)."
    header = ["| run | episodes | commit | started (UTC) | command |", "|---|---|---|---|---|"]
    return [*lines, "", *header, *rows, ""]


def _span(start: int, end: int) -> str:
    return f"{start + 1}–{end}" if end > start else "none kept"


def _failures_section(failures: dict[str, str]) -> list[str]:
    """The last 3,000 characters of each failed run's traceback; empty without failures."""
    lines: list[str] = []
    if failures:
        lines += ["## Failed runs", ""]
    for name, text in failures.items():
        lines += [f"### {name}", "", "```", text.rstrip()[-3000:], "```", ""]
    return lines
