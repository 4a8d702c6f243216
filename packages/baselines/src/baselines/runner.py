"""One bench job: a (task, agent, seed) run through ``ai_agent.loop.run_loop``, the run loop of every agent.

A run folder holds::

    config.json        the resolved configuration of this run (bench settings + the agent's own config)
    metrics.csv        one row per training episode (METRIC_FIELDS: the loop's schema + the bench's columns)
    tensorboard/       the same metrics as TensorBoard scalars (when tensorboard is installed)
    visits/episode_NNNNNN.npy   cumulative 50 x 50 ball-visitation counts after NNNNNN episodes
    checkpoint/        the agent's files + runner.pt (rows, grid, counters); replaced atomically
    progress.json      the current episode, for the bench's progress bars
    eval.gif           one evaluation episode at the end of training (seed 0 only)
    done.json          written last: the run is finished and will be skipped by a re-run
    error.txt          the traceback, if the run failed

Episodes, evaluations (``eval_episodes`` from ``ai_agent.loop.evaluation_seeds``), metrics, checkpoints
and resume are the loop's; the bench adds the visitation grid (a recorder), the model's ball error in
metres (from its MPC trainer), progress files, the GIF and the done marker.
"""

from __future__ import annotations

import dataclasses
import json
import os
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ai_agent.files import atomic_write_text, write_gif
from ai_agent.loop import METRIC_FIELDS as LOOP_FIELDS
from ai_agent.loop import TIMING_FIELDS, read_metrics, run_loop

__all__ = ["METRIC_FIELDS", "TIMING_FIELDS", "Job", "read_metrics", "run_job"]

METRIC_FIELDS = [*LOOP_FIELDS, "coverage", "max_height", "model_error_1step_m", "model_error_horizon_m"]
"""The loop's schema, then the bench's columns: the visitation grid's coverage and highest ball, and the
MPC agents' held-out ball error in metres (NaN for SAC)."""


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
    from baselines.coverage import VisitationGrid, VisitationRecorder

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
    resolved = {"task": job.task, "agent": job.agent, "seed": job.seed, "episodes": episodes, "bench": job.config}
    resolved["agent_config"] = own_config
    (folder / "config.json").write_text(json.dumps(resolved, indent=2, sort_keys=True))
    grid = VisitationGrid(trainer.env.unwrapped.layout.accessible_half_extents, config.grid)
    snapshots = {round(episodes * (k + 1) / config.snapshots) for k in range(config.snapshots)}
    visits = VisitationRecorder(grid, folder / "visits", snapshots)

    def progress(row: dict[str, Any]) -> None:
        done = int(row["episode"]) + 1
        _write_json(
            folder / "progress.json",
            {"status": "running", "episode": done, "episodes": episodes, "return": row["return"]},
        )

    rows = run_loop(
        trainer,
        folder,
        episodes,
        job.seed,
        eval_every=config.eval_every,
        eval_episodes=config.eval_episodes,
        checkpoint_every=config.checkpoint_every,
        fields=METRIC_FIELDS,
        recorders=[visits],
        progress=progress,
    )
    summary: dict[str, Any] = {"episodes": episodes, "wall_s": rows[-1]["wall_s"] if rows else 0.0}
    if job.record_gif:
        result = trainer.evaluate(job.seed + 2_000_000, render=True)
        write_gif(result.frames, folder / "eval.gif", fps=4)
        summary["gif_return"], summary["gif_success"] = result.ret, result.success
    trainer.close()
    _write_json(folder / "progress.json", {"status": "finished", "episode": episodes, "episodes": episodes})
    _write_json(folder / "done.json", summary)
    return summary


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(data))
