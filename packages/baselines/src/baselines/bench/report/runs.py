"""The runs of a bench folder as the report reads them back: one ``RunSummary`` per run folder
(``<task>/<agent>/seed<k>/``), its evaluations, visitation maps and hole columns, and the task's layout."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ai_agent.files import load_checkpoint
from ai_agent.loop import RUN_STATE, find_checkpoint, read_final_evaluation
from baselines.config import AGENTS, KNOWN_TASKS
from baselines.runner import TIMING_FIELDS, read_metrics

LABELS = {"ai": "active inference", "non-intrinsic": "non-intrinsic MPC", "sac": "SAC", "sac-her": "SAC + HER"}


@dataclass
class RunSummary:
    """One run folder's metrics (a row per training episode) and where it is, with what the tables read off
    them."""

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


Runs = dict[tuple[str, str], list[RunSummary]]
"""The bench's runs by (task, agent), as ``collect`` finds them."""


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


def visit_maps(group: list[RunSummary]) -> list[tuple[int, np.ndarray]]:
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


def task_layout(task: str) -> Any:
    """The task's ``tilted_envs.TableLayout`` (holes, target zone, accessible area)."""
    import gymnasium as gym

    import tilted_envs  # noqa: F401

    env = gym.make(task)
    layout = getattr(env.unwrapped, "layout")  # noqa: B009  (a TiltedPushingEnv: Env does not declare it)
    env.close()
    return layout


def task_hole_rows(task: str) -> tuple[float, ...]:
    from baselines.holes import hole_rows

    return hole_rows(task_layout(task))


def hole_flags(run: RunSummary, rows: int, episodes: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of a run's first ``episodes`` episodes (all by default), those that recorded the holes' columns: their
    indices; per episode, whether the ball got above each of the task's ``rows`` rows of holes and whether it
    fell into one (episodes x (rows + 1) booleans); and the step of the fall (NaN where it did not fall)."""
    taken = run.rows[:episodes]
    passed = np.array([r.get("hole_rows_passed", math.nan) for r in taken], dtype=float)
    trapped = np.array([r.get("trapped_step", math.nan) for r in taken], dtype=float)
    valid = ~np.isnan(passed)
    columns = [passed[valid] >= k + 1 for k in range(rows)] + [~np.isnan(trapped[valid])]
    return np.flatnonzero(valid), np.stack(columns, axis=1), trapped[valid]
