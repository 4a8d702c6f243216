"""One bench job: a (task, agent, seed) run, with one metrics schema for every agent, checkpoints and resume.

A run folder holds::

    config.json        the resolved configuration of this run (bench settings + the agent's own config)
    metrics.csv        one row per training episode (METRIC_FIELDS)
    tensorboard/       the same metrics as TensorBoard scalars (when tensorboard is installed)
    visits/episode_NNNNNN.npy   cumulative 50 x 50 ball-visitation counts after NNNNNN episodes
    checkpoint/        the agent's files + runner.pt (rows, grid, counters); replaced atomically
    progress.json      the current episode, for the bench's progress bars
    eval.gif           one evaluation episode at the end of training (seed 0 only)
    done.json          written last: the run is finished and will be skipped by a re-run
    error.txt          the traceback, if the run failed

Episode ``e`` resets the env with ``seed + e``; the evaluation before it runs ``eval_episodes`` episodes from
``ai_agent.loop.evaluation_seeds`` (the first ``seed + 1_000_000 + e``) and records their mean return and
success rate.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import shutil
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ai_agent.files import atomic_write, atomic_write_text, write_gif
from ai_agent.loop import (
    DIAGNOSTIC_FIELDS,
    evaluation_seeds,
    log_scalars,
    read_metrics,
    tensorboard_writer,
    write_metrics,
)

__all__ = ["METRIC_FIELDS", "Job", "read_metrics", "run_job"]

METRIC_FIELDS = [
    "episode",
    "env_steps",
    "wall_s",
    "return",
    "success",
    "eval_return",
    "eval_success",
    "coverage",
    "max_height",
    "planning_hz",
    "fit_s",
    "model_loss",
    *DIAGNOSTIC_FIELDS,
    "model_error_1step_m",
    "model_error_horizon_m",
]
TIMING_FIELDS = ("wall_s", "planning_hz", "fit_s")
"""Columns that depend on the machine's speed; everything else is reproducible from the seed."""


@dataclass
class Job:
    task: str
    agent: str
    seed: int
    folder: str
    config: dict[str, Any]
    """The bench config as a dict (BenchConfig.to_dict), so a job pickles to any process or Ray worker."""
    threads: int = 1
    record_gif: bool = False
    cost: float = 1.0
    """Expected cost relative to other jobs (orders the queue, weights the progress bar)."""

    @property
    def name(self) -> str:
        return f"{self.task}/{self.agent}/seed{self.seed}"


def run_job(job: Job) -> dict[str, Any]:
    """Run (or resume, or skip if finished) one job; never raises: failures come back with their traceback."""
    folder = Path(job.folder)
    done = folder / "done.json"
    if done.exists():
        return {"name": job.name, "status": "skipped", **json.loads(done.read_text())}
    try:
        summary = _run(job, folder)
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt):
            raise
        text = traceback.format_exc()
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "error.txt").write_text(text)
        _write_json(folder / "progress.json", {"status": "failed"})
        return {"name": job.name, "status": "failed", "traceback": text}
    return {"name": job.name, "status": "finished", **summary}


def _run(job: Job, folder: Path) -> dict[str, Any]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    import torch

    import tilted_envs  # noqa: F401  (registers the tasks)
    from baselines.config import SAC_AGENTS, BenchConfig, agent_config
    from baselines.coverage import VisitationGrid

    torch.set_num_threads(max(1, job.threads))
    config = BenchConfig.from_dict(job.config)
    episodes = config.episodes_for(job.task, job.agent)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "error.txt").unlink(missing_ok=True)

    if job.agent in SAC_AGENTS:
        from baselines.agents.sac import SACTrainer

        max_steps = gym.spec(job.task).max_episode_steps or 1000
        sac_config = config.sac_her if job.agent == "sac-her" else config.sac
        trainer: Any = SACTrainer(job.task, sac_config, job.seed, total_steps=episodes * max_steps)
        own_config = dataclasses.asdict(sac_config)
    else:
        from baselines.agents.mpc import MPCTrainer

        mpc_config = agent_config(config, job.agent, job.seed)
        trainer = MPCTrainer(job.task, mpc_config)
        own_config = mpc_config.to_dict()
    grid = VisitationGrid(trainer.env.unwrapped.layout.accessible_half_extents, config.grid)
    rows: list[dict[str, Any]] = []
    start, wall_offset, env_steps = 0, 0.0, 0
    checkpoint = _find_checkpoint(folder)
    if checkpoint is not None:
        state = torch.load(checkpoint / "runner.pt", weights_only=False)
        trainer.load(checkpoint)
        grid.load_state_dict(state["grid"])
        rows, start = state["rows"], state["episode"] + 1
        wall_offset, env_steps = state["wall_s"], state["env_steps"]
    resolved = {"task": job.task, "agent": job.agent, "seed": job.seed, "episodes": episodes, "bench": job.config}
    resolved["agent_config"] = own_config
    (folder / "config.json").write_text(json.dumps(resolved, indent=2, sort_keys=True))
    writer = tensorboard_writer(folder)
    snapshots = {round(episodes * (k + 1) / config.snapshots) for k in range(config.snapshots)}
    (folder / "visits").mkdir(exist_ok=True)
    started = time.perf_counter()
    for episode in range(start, episodes):
        row: dict[str, Any] = {"episode": episode, "eval_return": math.nan, "eval_success": math.nan}
        if (episode + 1) % config.eval_every == 0:
            results = [trainer.evaluate(s) for s in evaluation_seeds(job.seed, episode, config.eval_episodes)]
            row.update(
                eval_return=float(np.mean([r.ret for r in results])),
                eval_success=float(np.mean([r.success for r in results])),
            )
        result = trainer.train_episode(job.seed + episode)
        grid.add(result.positions)
        env_steps += result.steps
        row.update(
            env_steps=env_steps,
            wall_s=wall_offset + time.perf_counter() - started,
            success=float(result.success),
            coverage=grid.coverage,
            max_height=grid.max_height,
            **{"return": result.ret},
            **result.stats,
        )
        rows.append({k: row.get(k, math.nan) for k in METRIC_FIELDS})
        log_scalars(writer, rows[-1], episode)
        if episode + 1 in snapshots:
            snapshot = folder / "visits" / f"episode_{episode + 1:06d}.npy"
            atomic_write(snapshot, functools.partial(_save_npy, counts=grid.counts))
        if (episode + 1) % config.checkpoint_every == 0 or episode + 1 == episodes:
            write_metrics(folder / "metrics.csv", rows, METRIC_FIELDS)
            state = {
                "rows": rows,
                "grid": grid.state_dict(),
                "episode": episode,
                "wall_s": rows[-1]["wall_s"],
                "env_steps": env_steps,
            }
            if writer is not None:
                writer.flush()
            _save_checkpoint(folder, trainer, state)
        _write_json(
            folder / "progress.json",
            {"status": "running", "episode": episode + 1, "episodes": episodes, "return": result.ret},
        )
    if writer is not None:
        writer.close()
    summary: dict[str, Any] = {"episodes": episodes, "wall_s": rows[-1]["wall_s"] if rows else 0.0}
    if job.record_gif:
        result = trainer.evaluate(job.seed + 2_000_000, render=True)
        write_gif(result.frames, folder / "eval.gif", fps=4)
        summary["gif_return"], summary["gif_success"] = result.ret, result.success
    trainer.close()
    _write_json(folder / "progress.json", {"status": "finished", "episode": episodes, "episodes": episodes})
    _write_json(folder / "done.json", summary)
    return summary


def _find_checkpoint(folder: Path) -> Path | None:
    for name in ("checkpoint", "checkpoint.old"):
        if (folder / name / "runner.pt").exists():
            return folder / name
    return None


def _save_checkpoint(folder: Path, trainer: Any, state: dict[str, Any]) -> None:
    import torch

    tmp, final, old = folder / "checkpoint.tmp", folder / "checkpoint", folder / "checkpoint.old"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    trainer.save(tmp)
    torch.save(state, tmp / "runner.pt")  # written last: a checkpoint with runner.pt is complete
    if final.exists():
        shutil.rmtree(old, ignore_errors=True)
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)


def _save_npy(path: Path, counts: np.ndarray) -> None:
    np.save(path, counts)


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(data))
