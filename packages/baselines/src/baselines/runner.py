"""One bench job: a (task, agent, seed) run through ``ai_agent.loop.run_loop``, the run loop of every agent.

A run folder holds::

    config.json        the resolved configuration of this run (bench settings + the agent's own config)
    metrics.csv        one row per training episode (METRIC_FIELDS: the loop's schema + the bench's columns)
    tensorboard/       the same metrics as TensorBoard scalars (when tensorboard is installed)
    visits/episode_NNNNNN.npy   cumulative 50 x 50 ball-visitation counts after NNNNNN episodes
    checkpoint/        the agent's files + runner.pt (rows, grid, counters); replaced atomically
    final/             a finished run's published agent: what evaluating needs, without the training state
    .gitignore         written when the run finishes: keeps checkpoint/ out of a repository (final/ stays)
    progress.json      the current episode, for the bench's progress bars
    segments.json      one entry per start or resume of the run: the code's commit and the episode it began at
    eval.gif           one evaluation episode at the end of training (seed 0 only)
    done.json          written last: the run is finished and will be skipped by a re-run
    error.txt          the traceback, if the run failed

Episodes, evaluations (``eval_episodes`` from ``ai_agent.loop.evaluation_seeds``), metrics, checkpoints
and resume are the loop's; the bench adds the visitation grid (a recorder), the model's ball error in
metres (from its MPC learner), progress files, the GIF and the done marker.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import subprocess
import traceback
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ai_agent.episodes import GIF_SEED_OFFSET
from ai_agent.files import atomic_write_text, load_checkpoint
from ai_agent.gif import render_fps, write_gif
from ai_agent.loop import (
    ENV_MODULE,
    PUBLISHED,
    RUN_STATE,
    TIMING_FIELDS,
    env_module,
    find_checkpoint,
    read_metrics,
    run_loop,
)
from ai_agent.loop import METRIC_FIELDS as LOOP_FIELDS
from baselines.config import SAC_AGENTS, BenchConfig
from baselines.learners import make_learner
from tilted_envs.tilted_pushing import OBSERVATION_NAMES

__all__ = [
    "DEVICES",
    "FINISHED_IGNORE",
    "METRIC_FIELDS",
    "SEGMENTS",
    "TIMING_FIELDS",
    "Job",
    "code_commit",
    "read_metrics",
    "read_segments",
    "run_job",
]

FINISHED_IGNORE = ".gitignore"
"""Written into a run's folder when it finishes: ``checkpoint/`` (and ``checkpoint.old/``) stay out of a
repository that keeps the bench under ``results/``, so that only the published ``final/`` agent is kept
there. Removed when the run goes on (a raised budget), whose checkpoints are then kept again."""

_FINISHED_IGNORE_TEXT = (
    "# Written by the bench when this run finished: its published agent is final/. The full checkpoint,\n"
    "# which extending the run resumes from on this machine, stays out of the repository.\n"
    "/checkpoint/\n"
    "/checkpoint.old/\n"
)

DEVICES = ("cpu", "cuda")
"""Where a job's networks run (``--device``): the MPC agents' ``AgentConfig.device`` and SAC's."""

SATURATED_FIELDS = [f"saturated_{name}" for name in (*OBSERVATION_NAMES, "reward")]
"""``ai`` only: per observation row (and the reward), the fraction of its information-term entries at the
clamp over the episode's executed plans (``saturated_fraction`` is their mean)."""
METRIC_FIELDS = [
    *LOOP_FIELDS,
    "coverage",
    "max_height",
    "episode_max_height",
    "yaw_use",
    "model_error_1step_m",
    "model_error_horizon_m",
    *SATURATED_FIELDS,
    "hole_rows_passed",
    "trapped_step",
]
"""The loop's schema, then the bench's columns: the visitation grid's coverage and highest ball (over the run
and in this episode), the mean |yaw action| of the episode (in [0, 1]; NaN without rotation), the MPC agents'
held-out ball error in metres (NaN for SAC), the per-dimension clamp fractions, and the hole rows the ball
got above and the step it fell into a hole (``coverage.HoleRecorder``; NaN on a table without holes)."""

SEGMENTS = "segments.json"
"""The run's segments: every start or resume appends the commit of the code and the episode it starts at,
so a run that spans machines says which code trained which episodes (segment k trained the episodes from
its ``from_episode`` to the next segment's). A resume from an older state than a recorded segment's start
(the state that segment trained was lost with its machine) replaces that segment."""


@dataclass
class Job:
    task: str
    agent: str
    seed: int
    folder: str
    config: dict[str, Any]
    """The bench config as a dict (BenchConfig.to_dict), so a job pickles to any process or Ray worker."""
    threads: int = 1
    device: str = "cpu"
    """Where the agent's networks run (one of ``DEVICES``); not a setting of the bench: a run may resume on
    another device."""
    record_gif: bool = False
    cost: float = 1.0
    """Expected cost relative to other jobs (orders the queue, weights the progress bar)."""
    command: str = ""
    """The bench's command line that started this job, recorded with the segment it trains."""
    stop: int = 0
    """Train the run to this many episodes this time (``--until``: short of its budget, where it pauses with
    a checkpoint and a later bench goes on, the run the same as one that never paused); 0: its budget."""

    @property
    def name(self) -> str:
        return f"{self.task}/{self.agent}/seed{self.seed}"


def run_job(job: Job) -> dict[str, Any]:
    """Run (or resume, or skip if finished) one job.

    A run stopped at ``job.stop`` before its budget comes back ``paused`` (no ``done.json``: a re-run goes
    on). A failure of the run (any ``Exception``) comes back as a ``failed`` result with its traceback, also
    written to ``error.txt``; an interrupt (``KeyboardInterrupt``) or an exit (``SystemExit``) is not a
    failure of the job and passes through, so that Ctrl-C and ``sys.exit`` stop the bench.
    """
    folder = Path(job.folder)
    done = folder / "done.json"
    if done.exists():
        summary = json.loads(done.read_text())
        episodes = BenchConfig.from_dict(job.config).episodes_for(job.task, job.agent)
        if summary.get("episodes") == episodes:
            if not (folder / PUBLISHED).is_dir() and find_checkpoint(folder) is not None:
                try:
                    _publish(job, folder)  # finished by a version of the bench that published no MPC agent
                except Exception:
                    text = traceback.format_exc()
                    atomic_write_text(folder / "error.txt", text)
                    return {"name": job.name, "status": "failed", "traceback": text}
            return {"name": job.name, "status": "skipped", **summary}
        done.unlink()  # the bench's budget was raised: the run goes on from its last checkpoint
    try:
        summary = _run(job, folder)
    except Exception:
        text = traceback.format_exc()
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / "error.txt", text)
        _write_json(folder / "progress.json", {"status": "failed"})
        return {"name": job.name, "status": "failed", "traceback": text}
    return {"name": job.name, "status": summary.pop("status"), **summary}


def _checkpoint_every(config: BenchConfig, agent: str) -> int:
    """SAC's runs checkpoint ``sac_episode_factor`` times as seldom in episodes as the MPC agents', which is
    as often in training progress: its episodes are that many times as many and each 12-34x cheaper
    (docs/bench.md), and a checkpoint holds its replay buffer (10.8 MB at 90,000 steps, written in 0.08-0.09 s)."""
    return config.checkpoint_every * (config.sac_episode_factor if agent in SAC_AGENTS else 1)


def _run(job: Job, folder: Path) -> dict[str, Any]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    from baselines.coverage import VisitationGrid, VisitationRecorder
    from baselines.holes import HoleRecorder

    torch.set_num_threads(max(1, job.threads))
    config = BenchConfig.from_dict(job.config)
    episodes = config.episodes_for(job.task, job.agent)
    stop = min(episodes, job.stop) if job.stop else episodes
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "error.txt").unlink(missing_ok=True)
    (folder / FINISHED_IGNORE).unlink(missing_ok=True)  # not finished (any more): its checkpoints are kept again
    start = _episodes_done(folder)

    def report(status: str, episode: int, **extra: Any) -> None:
        # Every record says where this run started: the bench's bar counts only the episodes after it as its
        # work (bench/executor.py).
        record = {"status": status, "episode": episode, "episodes": episodes, "until": stop, "from_episode": start}
        _write_json(folder / "progress.json", {**record, **extra})

    if stop < episodes and start >= stop:  # paused here before: nothing to do until the bench goes further
        report("paused", start)
        return {"status": "paused", "episodes": start, "wall_s": 0.0}
    _add_segment(folder, start, job.command)
    report("running", start)  # before the seconds the learner takes: a fresh machine has no progress.json

    own_config = _own_config(job, config)
    learner = make_learner(job.task, job.agent, own_config, job.seed, episodes, job.device)
    resolved = {"task": job.task, "agent": job.agent, "seed": job.seed, "episodes": episodes, "bench": job.config}
    resolved["agent_config"] = own_config
    resolved[ENV_MODULE] = env_module(job.task)  # so that python -m ai_agent eval needs no --import
    atomic_write_text(folder / "config.json", json.dumps(resolved, indent=2, sort_keys=True))
    grid = VisitationGrid(learner.env.unwrapped.layout.accessible_half_extents, config.grid)
    snapshots = {round(episodes * (k + 1) / config.snapshots) for k in range(config.snapshots)}
    visits = VisitationRecorder(grid, folder / "visits", snapshots)
    recorders: list[Any] = [visits, HoleRecorder(learner.env.unwrapped.layout)]
    if config.information_maps and job.agent not in SAC_AGENTS:
        from baselines.information_map import InformationMapRecorder

        recorders.append(InformationMapRecorder(learner, grid, folder / "maps", config.information_maps))

    def progress(row: dict[str, Any]) -> None:
        report("running", int(row["episode"]) + 1, **{"return": row["return"]})

    rows = run_loop(
        learner,
        folder,
        episodes,
        job.seed,
        eval_every=config.eval_every,
        eval_episodes=config.eval_episodes,
        checkpoint_every=_checkpoint_every(config, job.agent),
        fields=METRIC_FIELDS,
        recorders=recorders,
        progress=progress,
        stop=stop,
    )
    if stop < episodes:
        learner.close()
        report("paused", stop)
        return {"status": "paused", "episodes": stop, "wall_s": rows[-1]["wall_s"] if rows else 0.0}
    summary: dict[str, Any] = {"episodes": episodes, "wall_s": rows[-1]["wall_s"] if rows else 0.0}
    if job.record_gif:
        result = learner.evaluate(job.seed + GIF_SEED_OFFSET, render=True)
        write_gif(result.frames, folder / "eval.gif", fps=render_fps(learner.env))
        summary["gif_return"], summary["gif_success"] = result.ret, result.success
    learner.close()
    # The trained agent without what only training needs: what is published. The checkpoint beside it, with
    # everything, is what extending the run resumes from.
    _publish(job, folder)
    report("finished", episodes)
    _write_json(folder / "done.json", summary)
    return {"status": "finished", **summary}


def _own_config(job: Job, config: BenchConfig) -> dict[str, Any]:
    """The job's agent settings as its ``config.json`` records them (``agent_config``)."""
    from baselines.config import agent_config

    if job.agent in SAC_AGENTS:
        return dataclasses.asdict(config.sac_her if job.agent == "sac-her" else config.sac)
    return agent_config(config, job.agent, job.seed, job.device).to_dict()


def _publish(job: Job, folder: Path) -> None:
    """``final/`` from the finished run's last checkpoint, and the ``.gitignore`` that keeps the checkpoint out
    of a repository. From the checkpoint, not from the learner in memory: the final evaluation and the GIF
    have drawn from the agent's evaluation generator since, and the published agent is to evaluate exactly
    as the checkpoint does. It holds SAC's actor alone (0.3 MB instead of 10-15 MB with the replay buffer),
    or the MPC agents' models, normalizers and plan cache without the replay buffer, optimizer and training
    generators (at 1,000 episodes about 5 MB instead of 6); extending the run resumes from the checkpoint,
    where this machine still has it."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    config = BenchConfig.from_dict(job.config)
    episodes = config.episodes_for(job.task, job.agent)
    learner = make_learner(job.task, job.agent, _own_config(job, config), job.seed, episodes, job.device)
    checkpoint = find_checkpoint(folder)
    if checkpoint is None:
        raise FileNotFoundError(f"{folder} is finished but holds no checkpoint to publish its agent from")
    learner.load(checkpoint)
    final = folder / PUBLISHED
    final.mkdir(exist_ok=True)
    learner.save_policy(final)
    learner.close()
    atomic_write_text(folder / FINISHED_IGNORE, _FINISHED_IGNORE_TEXT)


def _episodes_done(folder: Path) -> int:
    """Training episodes the run's latest checkpoint holds (0 without one)."""
    checkpoint = find_checkpoint(folder)
    if checkpoint is None:
        return 0
    return int(load_checkpoint(checkpoint / RUN_STATE, "a run's")["episode"]) + 1


def _add_segment(folder: Path, start: int, command: str = "") -> None:
    # A segment that began at or after this start trained episodes whose state was lost (its machine
    # stopped before they were kept): what this segment trains replaces them.
    segments = [segment for segment in read_segments(folder) if segment["from_episode"] < start]
    segments.append(
        {
            "commit": code_commit(),
            "from_episode": start,
            "started": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            **({"command": command} if command else {}),
        }
    )
    atomic_write_text(folder / SEGMENTS, json.dumps(segments, indent=2) + "\n")


def read_segments(folder: str | Path) -> list[dict[str, Any]]:
    """The run's segments (``SEGMENTS``), oldest first; empty for a run recorded before they existed."""
    path = Path(folder) / SEGMENTS
    if not path.exists():
        return []
    data: list[dict[str, Any]] = json.loads(path.read_text())
    return data


@functools.cache
def code_commit() -> str:
    """The git commit of the code that runs (``-dirty`` when the packages' tracked files have local changes),
    or ``unknown`` outside a git checkout. Changes elsewhere (a bench's results/ folder) do not count.

    Asked once per process: a worker keeps the code it imported, so a later commit on disk is not its code."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ":/packages", ":/constraints.txt"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return head.stdout.strip()[:12] + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(data))
