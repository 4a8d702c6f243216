"""Where an MPC agent expects information: its information gain, expected return and clamp over the table.

    python -m baselines.information_map RUN_FOLDER [--out DIR] [--xs=-0.15:0.15:7] [--ys=-0.15:0.20:8]
                                        [--reset-seed 1] [--set objective.KEY=VALUE] [--threads 1]
                                        [--no-progress]

``RUN_FOLDER`` is a bench run of an MPC agent (``<bench>/<task>/<ai|non-intrinsic>/seed<k>``); its latest
checkpoint (else its published ``final/`` agent) is loaded. For every ball start of a grid over the table
the ball is placed at rest with the finger 3 cm below it, the agent plans one step *with* the information
term (the non-intrinsic twin's model is scored by the ``ai`` objective with the same settings), and the
chosen plan's information gain, expected return and clamped fraction are recorded, with each observation
dimension's share of the divergence between members and of the clamp. The ball's visits around each start
come from the run's visitation grid at the same episode. On the Maze the starts that lie on a hole are left
out (NaN in the maps and the CSV; the summary counts them as ``cells_on_holes``). The agent, its plan cache
and its generators are left as they were (the map plans with its own generator and remembers nothing).

Writes ``information_map.csv`` (one row per start), ``information_map.png`` (the maps beside the visits)
and ``information_dimensions.png`` (the per-dimension shares, in the start row against the cells the ball
never visited), and prints the summary: the information gain in the start row, in never-visited cells,
their ratio, and Spearman's rank correlation between visits and information gain over the grid (below 0:
the agent expects more information where its ball has been less).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
from pathlib import Path
from typing import Any, cast

import numpy as np

__all__ = ["InformationMapRecorder", "information_map", "main", "map_run", "summarize", "visits_around"]

FINGER_OFFSET = 0.03
"""m: the finger starts this far below the ball, as at a reset."""
DEFAULT_XS = np.linspace(-0.15, 0.15, 7)
"""Ball x starts of the default grid (m): the finger's reach across the table, every 5 cm."""
DEFAULT_YS = np.linspace(-0.15, 0.20, 8)
"""Ball y starts of the default grid (m): from the start row to above the target zone, every 5 cm."""


def information_map(
    agent: Any,
    env: Any,
    xs: np.ndarray,
    ys: np.ndarray,
    reset_seed: int = 1,
    seed: int = 0,
    progress: bool = False,
    objective_overrides: list[str] | None = None,
) -> dict[str, Any]:
    """Plan once from every ball start ``(x, y)`` of the grid ``xs x ys`` (table frame, m) with the information
    term on, and record what the chosen plan is worth. Starts on a hole are not planned from (NaN).

    ``agent`` is an :class:`ai_agent.Agent`, ``env`` a tilted task (a separate instance from the one it
    trains on: resets move its generator). ``objective_overrides`` (``objective.KEY=VALUE``) score the same
    model with another objective: what a change of the information term would see; ``model.fixed_std=VALUE``
    scores a fixed-std model with another std (put back afterwards). Returns arrays
    ``[len(ys), len(xs)]``: ``information_gain``, ``extrinsic`` and ``saturated_fraction``, and
    ``[len(ys), len(xs), D]``: ``divergence`` and ``saturated`` per dimension (the state's rows, then the
    reward).
    """
    items = list(objective_overrides or [])
    model_items = [item for item in items if item.startswith("model.")]
    if not model_items:
        return _plan_over_grid(agent, env, xs, ys, reset_seed, seed, progress, items)
    std = None
    for item in model_items:
        key, _, value = item.partition("=")
        if key.strip() != "model.fixed_std":
            raise ValueError(f"of the model's settings only model.fixed_std changes what the map scores, got {item!r}")
        try:
            std = float(value)
        except ValueError:
            raise ValueError(f"model.fixed_std must be a number, got {value!r}") from None
    assert std is not None
    before = agent.dynamics.config.fixed_std
    agent.dynamics.set_fixed_std(std)
    try:
        others = [item for item in items if item not in model_items]
        return _plan_over_grid(agent, env, xs, ys, reset_seed, seed, progress, others)
    finally:
        agent.dynamics.set_fixed_std(before)


def _plan_over_grid(
    agent: Any,
    env: Any,
    xs: np.ndarray,
    ys: np.ndarray,
    reset_seed: int,
    seed: int,
    progress: bool,
    objective_overrides: list[str],
) -> dict[str, Any]:
    """:func:`information_map` with the model as it is."""
    import torch
    from tqdm import tqdm

    from ai_agent.config import apply_overrides
    from ai_agent.objectives.free_energy import ExpectedFreeEnergy

    objective = agent.objective
    if not agent.config.objective.intrinsic or objective_overrides:
        settings = dataclasses.replace(agent.config.objective, intrinsic=True)
        own = []
        for item in objective_overrides or []:
            if not item.startswith("objective."):
                raise ValueError(
                    f"only objective.KEY=VALUE settings and model.fixed_std change what the map scores, got {item!r}"
                )
            own.append(item.removeprefix("objective."))
        apply_overrides(settings, own)
        objective = ExpectedFreeEnergy(agent.dynamics, settings, objective.action_low, objective.action_high)
        if not any(item.startswith("objective.reward_weight=") for item in objective_overrides or []):
            objective.reward_weight = agent.objective.reward_weight  # the adaptive weight the run had reached
    generator = torch.Generator(device=agent.device).manual_seed(seed)
    layout = getattr(env.unwrapped, "layout", None)
    shape = (len(ys), len(xs))
    out: dict[str, Any] = {k: np.full(shape, np.nan) for k in ("information_gain", "extrinsic", "saturated_fraction")}
    previous = agent.planner._previous  # the planner's warm start: put back afterwards
    # A start on a hole (the Maze) is a ball that falls in at once: nothing to explore from there. Its cell
    # stays NaN and the summary leaves it out.
    cells = [
        (r, c)
        for r in range(len(ys))
        for c in range(len(xs))
        if layout is None or layout.hole_index(float(xs[c]), float(ys[r])) < 0
    ]
    if not cells:
        raise ValueError("every start of the grid lies on a hole: choose starts on the table's surface")
    for r, c in tqdm(cells, desc="information map", unit="start", disable=not progress, dynamic_ncols=True):
        x, y = float(xs[c]), float(ys[r])
        options = {"ball_position": (x, y), "finger_position": (x, y - FINGER_OFFSET)}
        observation, _ = env.reset(seed=reset_seed, options=options)
        with torch.no_grad():
            raw = torch.as_tensor(observation, dtype=torch.float32, device=agent.device)
            state = agent.dynamics.normalize_obs(raw)
            objective.start_episode()  # a uniform posterior, as at an episode's first step
            agent.planner.reset()

            def value(candidates: torch.Tensor, state: torch.Tensor = state) -> torch.Tensor:
                values: torch.Tensor = objective(state, candidates, generator=generator)[0]
                return values

            plan, _ = agent.planner.plan(value, state, generator, remember=False, cache_key=raw)
            diagnosis = objective.diagnose(state, plan, generator)
            parts = objective.dimensions(state, plan, generator)
        out["information_gain"][r, c] = diagnosis["information_gain"]
        out["extrinsic"][r, c] = diagnosis["extrinsic"]
        out["saturated_fraction"][r, c] = diagnosis["saturated_fraction"]
        for key in ("divergence", "saturated"):
            values = parts["divergence" if key == "divergence" else "saturated_fraction"].cpu().numpy()
            out.setdefault(key, np.full((*shape, len(values)), np.nan))[r, c] = values
    agent.planner.reset()
    agent.planner._previous = previous
    objective.start_episode()
    return out


def visits_around(counts: np.ndarray, half_extents: tuple[float, float], xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The ball's visits (a :class:`baselines.coverage.VisitationGrid`'s counts) in the box around each grid
    point, half-way to its neighbours: ``[len(ys), len(xs)]``."""
    hx, hy = half_extents
    cells = counts.shape[0]
    centres_x = -hx + (np.arange(cells) + 0.5) * 2 * hx / cells
    centres_y = -hy + (np.arange(cells) + 0.5) * 2 * hy / cells

    def edges(points: np.ndarray, half: float) -> np.ndarray:
        mid = (points[1:] + points[:-1]) / 2 if len(points) > 1 else np.array([])
        return np.concatenate(([-half - 1.0], mid, [half + 1.0]))

    ex, ey = edges(np.asarray(xs, dtype=float), hx), edges(np.asarray(ys, dtype=float), hy)
    col = np.digitize(centres_x, ex) - 1
    row = np.digitize(centres_y, ey) - 1
    out = np.zeros((len(ys), len(xs)), dtype=np.int64)
    for r in range(len(ys)):
        for c in range(len(xs)):
            out[r, c] = counts[np.ix_(row == r, col == c)].sum()
    return out


def summarize(result: dict[str, Any], visits: np.ndarray) -> dict[str, float]:
    """The start row's (the grid's lowest y) mean information gain, the never-visited cells', their ratio
    and Spearman's rank correlation between visits and information gain over all cells; cells that were not
    planned from (NaN: starts on a hole) are left out, and ``cells_on_holes`` counts them."""
    info = result["information_gain"]
    planned = np.isfinite(info)
    never = (visits == 0) & planned
    start = float(np.mean(info[0][planned[0]])) if planned[0].any() else float("nan")
    unvisited = float(np.mean(info[never])) if never.any() else float("nan")
    return {
        "information_gain_start_row": start,
        "information_gain_never_visited": unvisited,
        "never_visited_cells": float(never.sum()),
        "ratio_never_to_start": unvisited / start if start else float("nan"),
        "spearman_visits_information": _spearman(visits[planned].astype(float), info[planned]),
        "cells_on_holes": float((~planned).sum()),
    }


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    def ranks(v: np.ndarray) -> np.ndarray:
        order = np.argsort(v, kind="stable")
        r = np.empty(len(v))
        r[order] = np.arange(len(v), dtype=float)
        for value in np.unique(v):  # ties share their mean rank
            tied = v == value
            r[tied] = r[tied].mean()
        return r

    ra, rb = ranks(a), ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def _run_visits(run_folder: Path, episodes: int) -> tuple[np.ndarray, int]:
    """The run's visitation counts at ``episodes`` (its checkpoint's grid), else at its latest snapshot before."""
    from ai_agent.files import load_checkpoint
    from ai_agent.loop import RUN_STATE, find_checkpoint

    checkpoint = find_checkpoint(run_folder)
    if checkpoint is not None:
        state = load_checkpoint(checkpoint / RUN_STATE, "a run's")
        return np.asarray(state["grid"]["counts"]), int(state["episode"]) + 1
    snapshots = sorted((run_folder / "visits").glob("episode_*.npy"))
    usable = [p for p in snapshots if int(p.stem.split("_")[1]) <= episodes]
    if not usable:
        raise FileNotFoundError(f"{run_folder} has no visitation snapshot at or before episode {episodes}")
    return np.load(usable[-1]), int(usable[-1].stem.split("_")[1])


def map_run(
    run_folder: Path,
    out: Path,
    xs: np.ndarray,
    ys: np.ndarray,
    reset_seed: int = 1,
    threads: int = 1,
    progress: bool = False,
    objective_overrides: list[str] | None = None,
) -> dict[str, Any]:
    """The information map of a run's latest agent, written to ``out`` (CSV and two PNGs); returns the summary.
    ``objective_overrides``: score its model with another objective (:func:`information_map`)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym

    from ai_agent.cli import torch_threads
    from ai_agent.loop import PUBLISHED
    from baselines.config import SAC_AGENTS
    from baselines.learners import agent_folder, make_learner, read_run_config

    if threads < 1:
        raise ValueError(f"threads must be a positive integer, got {threads}")
    config = read_run_config(run_folder)
    if config["agent"] in SAC_AGENTS:
        raise ValueError(f"{run_folder} is a {config['agent']} run: only the MPC agents have a model to map")
    checkpoint = agent_folder(run_folder)
    if checkpoint is None:
        raise FileNotFoundError(f"{run_folder} holds no complete checkpoint and no published agent ({PUBLISHED}/)")
    with torch_threads(threads):  # process-wide: restored on return
        args = (config["task"], config["agent"], config["agent_config"], config["seed"], config["episodes"])
        learner = make_learner(*args)
        learner.load(checkpoint)
        agent = learner.agent
        env = gym.make(config["task"])
        base: Any = env.unwrapped
        result = information_map(
            agent, env, xs, ys, reset_seed, progress=progress, objective_overrides=objective_overrides
        )
        counts, at = _run_visits(run_folder, agent.episodes_seen)
        visits = visits_around(counts, base.layout.accessible_half_extents, xs, ys)
        env.close()
        learner.close()
    title = f"{run_folder} after {agent.episodes_seen} episodes"
    return write_map(out, result, counts, visits, base, xs, ys, title, agent.episodes_seen, at)


def write_map(
    out: Path,
    result: dict[str, Any],
    counts: np.ndarray,
    visits: np.ndarray,
    base: Any,
    xs: np.ndarray,
    ys: np.ndarray,
    title: str,
    episodes: int,
    visits_at: int,
) -> dict[str, float]:
    """``information_map.csv``, ``.json`` (the summary), ``.png`` and ``information_dimensions.png`` in ``out``."""
    names = (*base.observation_names, "reward")
    summary = {**summarize(result, visits), "episodes": float(episodes), "visits_at_episode": float(visits_at)}
    out.mkdir(parents=True, exist_ok=True)
    _write_csv(out / "information_map.csv", result, visits, xs, ys, names)
    (out / "information_map.json").write_text(json.dumps(summary, indent=2) + "\n")
    _plot_maps(out / "information_map.png", result, counts, base, xs, ys, title)
    _plot_dimensions(out / "information_dimensions.png", result, visits, names, title)
    return summary


class InformationMapRecorder:
    """The run loop's recorder that saves the information map after the training episodes ``at`` (counted
    from 1) in ``folder/episode_NNNNNN/``, on the default grid, from the learner's agent and the run's
    visitation grid (:class:`baselines.coverage.VisitationRecorder` records before it, so the counts include
    the episode). It plans with its own generator and env and puts the planner back: the run is unchanged."""

    name = "maps"
    fields: tuple[str, ...] = ()

    def __init__(self, learner: Any, grid: Any, folder: Path, at: Any) -> None:
        import gymnasium as gym

        self.learner, self.grid, self.folder, self.at = learner, grid, Path(folder), set(at)
        self.env = gym.make(learner.task)
        self.xs, self.ys = DEFAULT_XS, DEFAULT_YS

    def record(self, episode: int, result: Any, row: dict[str, Any]) -> None:
        if episode + 1 not in self.at:
            return
        agent, base = self.learner.agent, cast(Any, self.env.unwrapped)
        grid = information_map(agent, self.env, self.xs, self.ys)
        counts = self.grid.counts
        visits = visits_around(counts, base.layout.accessible_half_extents, self.xs, self.ys)
        title = f"{self.learner.task}, seed {agent.config.seed}, after {episode + 1} episodes"
        write_map(self.folder / f"episode_{episode + 1:06d}", grid, counts, visits, base, self.xs, self.ys, title,
                  episode + 1, episode + 1)  # fmt: skip

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


def _write_csv(
    path: Path, result: dict[str, Any], visits: np.ndarray, xs: np.ndarray, ys: np.ndarray, names: tuple[str, ...]
) -> None:
    header = ["x", "y", "visits", "information_gain", "extrinsic", "saturated_fraction"]
    header += [f"divergence_{n}" for n in names] + [f"saturated_{n}" for n in names]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r, y in enumerate(ys):
            for c, x in enumerate(xs):
                row: list[Any] = [f"{x:.4f}", f"{y:.4f}", int(visits[r, c])]
                row += [f"{result[k][r, c]:.6g}" for k in ("information_gain", "extrinsic", "saturated_fraction")]
                row += [f"{v:.6g}" for v in result["divergence"][r, c]]
                row += [f"{v:.6g}" for v in result["saturated"][r, c]]
                w.writerow(row)


def _plot_maps(
    path: Path, result: dict[str, Any], counts: np.ndarray, base: Any, xs: np.ndarray, ys: np.ndarray, title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    hx, hy = base.layout.accessible_half_extents
    dx = (xs[1] - xs[0]) if len(xs) > 1 else 0.05
    dy = (ys[1] - ys[0]) if len(ys) > 1 else 0.05
    box = [xs[0] - dx / 2, xs[-1] + dx / 2, ys[0] - dy / 2, ys[-1] + dy / 2]
    panels = [
        ("ball visits (log10 1 + n)", np.log10(1 + counts), [-hx, hx, -hy, hy], "Greys"),
        ("information gain of the plan (nats)", result["information_gain"], box, "viridis"),
        ("expected return of the plan", result["extrinsic"], box, "magma"),
        ("entries at the clamp (fraction)", result["saturated_fraction"], box, "cividis"),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.6))
    target = base.layout.target
    for ax, (label, values, extent, cmap) in zip(axes, panels, strict=True):
        image = ax.imshow(values, origin="lower", extent=extent, cmap=cmap, aspect="equal")
        fig.colorbar(image, ax=ax, shrink=0.8)
        for rect, color in ((target, "red"), *((hole, "orange") for hole in base.layout.holes)):
            ax.add_patch(
                Rectangle(
                    (rect.x0, rect.y0), rect.x1 - rect.x0, rect.y1 - rect.y0, fill=False, edgecolor=color, linewidth=1.2
                )
            )
        ax.set_xlim(-hx, hx)
        ax.set_ylim(-hy, hy)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m), uphill")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_dimensions(
    path: Path, result: dict[str, Any], visits: np.ndarray, names: tuple[str, ...], title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    planned = np.isfinite(result["information_gain"])
    never = (visits == 0) & planned
    groups = [("start row", np.zeros_like(never, dtype=bool))]
    groups[0][1][0] = planned[0]
    if never.any():
        groups.append(("never-visited cells", never))
    fig, axes = plt.subplots(1, 2, figsize=(13, 4))
    width = 0.8 / len(groups)
    index = np.arange(len(names))
    for k, (label, mask) in enumerate(groups):
        for ax, key in zip(axes, ("divergence", "saturated"), strict=True):
            ax.bar(index + k * width, result[key][mask].mean(axis=0), width, label=label)
    for ax, label in zip(axes, ("divergence per entry (nats)", "entries at the clamp (fraction)"), strict=True):
        ax.set_xticks(index + width * (len(groups) - 1) / 2, names, rotation=45, ha="right")
        ax.set_ylabel(label)
        ax.legend()
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _axis(text: str) -> np.ndarray:
    try:
        low, high, count = text.split(":")
        values = np.linspace(float(low), float(high), int(count))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH:COUNT, e.g. -0.15:0.15:7; got {text!r}") from None
    if len(values) < 1:
        raise argparse.ArgumentTypeError(f"COUNT must be >= 1, got {text!r}")
    return values


def main(argv: list[str] | None = None) -> None:
    from ai_agent.cli import THREADS_HELP, positive_int

    parser = argparse.ArgumentParser(
        prog="python -m baselines.information_map",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("run", type=Path, help="a bench run folder of an MPC agent: <bench>/<task>/<agent>/seed<k>")
    parser.add_argument("--out", type=Path, help="where the CSV and PNGs go (default: RUN/information_map)")
    parser.add_argument(
        "--xs", type=_axis, default=DEFAULT_XS, help="ball x starts (m), LOW:HIGH:COUNT; write --xs=-0.15:0.15:7"
    )
    parser.add_argument("--ys", type=_axis, default=DEFAULT_YS, help="ball y starts, LOW:HIGH:COUNT (m)")
    parser.add_argument("--reset-seed", type=int, default=1, help="the env's reset seed at every start")
    parser.add_argument("--threads", type=positive_int, default=1, help=THREADS_HELP)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="objective.KEY=VALUE",
        help="score the run's model with another objective setting (repeatable), e.g. objective.estimator=pairwise_kl;"
        " model.fixed_std=VALUE scores a fixed-std model with another std",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        summary = map_run(
            args.run,
            args.out or args.run / "information_map",
            args.xs,
            args.ys,
            args.reset_seed,
            args.threads,
            not args.no_progress,
            args.set,
        )
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    for key, value in summary.items():
        print(f"{key}: {value:.4g}")


if __name__ == "__main__":
    main()
