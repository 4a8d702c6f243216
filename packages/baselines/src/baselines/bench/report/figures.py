"""The report's figures (matplotlib, imported only when one is drawn): the learning curves, the cumulative
successes, the visitation maps and the holes' fractions."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from baselines.bench.report.runs import LABELS, Runs, RunSummary, evaluation_points, hole_flags, task_layout, visit_maps
from baselines.bench.report.statistics import binned_fractions, confidence_interval
from baselines.config import AGENTS, KNOWN_TASKS

COLORS = {"ai": "tab:blue", "non-intrinsic": "tab:orange", "sac": "tab:purple", "sac-her": "tab:green"}


def curves(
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
            target = task_layout(task).target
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


def evaluation_figure(runs: Runs, path: Path) -> bool:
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


def successes_figure(runs: Runs, path: Path) -> None:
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


def hole_panels(rows: tuple[float, ...]) -> list[str]:
    """What each of the holes' columns counts (the figure's panel titles and the table's headers): the ball
    above each row of holes, then its fall into one."""
    return [f"above the row at y = {y:+.3f} m" for y in rows] + ["fell into a hole"]


def holes_figure(
    task: str, groups: dict[str, list[RunSummary]], rows: tuple[float, ...], path: Path, bin_episodes: int
) -> None:
    """One panel per column of ``hole_panels``: per agent of ``groups``, the fraction of its seeds' training
    episodes per ``bin_episodes`` (up to the episodes every seed has) in which the ball got above the row of
    holes, or fell into one."""
    import matplotlib.pyplot as plt

    panels = hole_panels(rows)
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.8), squeeze=False)
    for agent, group in groups.items():
        flags = [hole_flags(run, len(rows)) for run in group]  # per run: episodes x panels
        shortest = min(len(run.rows) for run in group)
        for p, ax in enumerate(axes[0]):
            centres, fractions = binned_fractions([(f[0], f[1][:, p]) for f in flags], shortest, bin_episodes)
            ax.plot(centres, fractions, color=COLORS[agent], marker="o", ms=3, label=_labelled(agent, len(group)))
    for ax, title in zip(axes[0], panels, strict=True):
        ax.set_title(f"{task}: ball {title}", fontsize=9)
        ax.set_xlabel("training episodes")
        ax.set_ylabel(f"fraction of episodes (per {bin_episodes})")
        ax.set_ylim(-0.02, 1.02)
        _grid_and_legend(ax)
    _save(fig, path)


def visits_figure(task: str, runs: dict[tuple[str, str], list[RunSummary]], path: Path) -> bool:
    """Seed 0's cumulative visitation maps at its saved points, one row per agent; uphill at the top."""
    rows = [
        (LABELS[agent], [(f"episode {e}", counts) for e, counts in maps])
        for agent in AGENTS
        if (maps := visit_maps(runs.get((task, agent), [])))
    ]
    return _draw_visits(task, rows, f"{task}: cumulative ball visitation, seed 0", path)


def visits_by_seed_figure(task: str, runs: dict[tuple[str, str], list[RunSummary]], path: Path) -> bool:
    """Every seed's latest cumulative visitation map, one row per agent: whether seed 0 is typical."""
    rows = []
    for agent in AGENTS:
        latest = [
            (f"seed {run.seed}, episode {maps[-1][0]}", maps[-1][1])
            for run in runs.get((task, agent), [])
            if (maps := visit_maps([run]))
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


def _outlines(task: str, cells: int) -> tuple[list[tuple[Any, str]], Callable[[float, float], tuple[float, float]]]:
    """The task's holes (white) and target zone (red) as rectangles in grid-cell coordinates."""
    layout = task_layout(task)
    hx, hy = layout.accessible_half_extents

    def cell(x: float, y: float) -> tuple[float, float]:
        return (x + hx) / (2 * hx) * cells - 0.5, (y + hy) / (2 * hy) * cells - 0.5

    return [(r, "white") for r in layout.holes] + [(layout.target, "red")], cell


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
