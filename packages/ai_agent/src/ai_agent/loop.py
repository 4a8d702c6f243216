"""The run loop every agent goes through: episodes, evaluations, metrics, checkpoints, resume.

``run_loop`` trains any :class:`~ai_agent.episodes.Learner` (this package's agent, the bench's SAC, a
scripted policy) for a number of episodes in an ``out`` folder::

    metrics.csv              one row per training episode (METRIC_FIELDS, plus the caller's columns)
    tensorboard/             the same metrics as TensorBoard scalars (when tensorboard is installed)
    checkpoint/              the learner's files + runner.pt (rows, counters, recorders), replaced atomically

Episode ``e`` resets the env with ``seed + e``; before every episode ``e`` with ``(e + 1) % eval_every ==
0`` (once the learner's random episodes are over) it runs ``eval_episodes`` evaluation episodes from
``evaluation_seeds`` and records their mean return and success rate. Every ``checkpoint_every`` episodes
(and after the last) it writes the metrics and the checkpoint, and after the last training episode it
evaluates the final model once more (``final_eval.json``); ``run_loop`` on the same folder resumes
from there, and its metrics then equal those of an uninterrupted run (the learner's random generators are
part of its checkpoint). :class:`Recorder` objects add their own columns and state (the bench's
visitation grid).

``run`` is this package's front end (``python -m ai_agent train``): an env id and an ``AgentConfig``,
the run's settings recorded in ``config.json`` and checked on resume.
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch

from ai_agent.agent import Agent
from ai_agent.config import AgentConfig, changed_settings, describe_changes
from ai_agent.episodes import (
    EVAL_SEED_OFFSET,
    AgentLearner,
    EpisodeResult,
    Learner,
    evaluation_seeds,
    rollout,
    run_episode,
    step_counter,
)
from ai_agent.files import atomic_write, atomic_write_text, hold_folder, load_checkpoint, plain_values, replace_folder

__all__ = [
    "CHECKPOINT",
    "DIAGNOSTIC_FIELDS",
    "ENV_MODULE",
    "EVAL_SEED_OFFSET",
    "FINAL_EVALUATION",
    "METRIC_FIELDS",
    "PUBLISHED",
    "RUN_STATE",
    "TIMING_FIELDS",
    "Recorder",
    "RunConfig",
    "env_module",
    "evaluation_seeds",
    "find_checkpoint",
    "import_env_module",
    "log_scalars",
    "read_final_evaluation",
    "read_metrics",
    "rollout",
    "run",
    "run_episode",
    "run_loop",
    "tensorboard_writer",
    "write_metrics",
]

DIAGNOSTIC_FIELDS = [
    "information_gain_first",
    "information_gain_mean",
    "information_gain_max",
    "extrinsic_mean",
    "saturated_fraction",
    "value_spread",
]
"""What the agent's executed plans looked like over a training episode (``Agent.end_episode``'s statistics)."""
METRIC_FIELDS = [
    "episode",
    "env_steps",
    "wall_s",
    "return",
    "success",
    "eval_return",
    "eval_success",
    "planning_hz",
    "planning_s",
    "fit_s",
    "model_loss",
    "gradient_steps",
    "reward_weight",
    *DIAGNOSTIC_FIELDS,
    "model_rmse_one_step",
    "model_rmse_horizon",
]
"""The metrics schema of every run: the loop's columns, then the learners' statistics (NaN where a learner
has none, e.g. SAC's planning rate). Callers add their own columns after these (the bench: coverage...)."""
TIMING_FIELDS = ("wall_s", "planning_hz", "planning_s", "fit_s")
"""Columns that depend on the machine's speed; everything else is reproducible from the seed."""
PUBLISHED = "final"
"""A finished run's published agent (the bench writes it: the agent as it evaluates, without its training
state), where a clone of a repository that keeps runs has no checkpoint."""
CHECKPOINT = "checkpoint"
"""The checkpoint folder of a run (``<CHECKPOINT>.old`` while one replaces another)."""
RUN_STATE = "runner.pt"
"""The loop's file in a checkpoint folder, written last: a folder that holds it is complete."""
FINAL_EVALUATION = "final_eval.json"
"""The evaluation of the model after the last training episode: ``eval_episodes`` episodes, as the rows'."""


class Recorder(Protocol):
    """Adds columns to every metrics row and keeps state across a resume (e.g. a visitation grid)."""

    @property
    def name(self) -> str:
        """Its key in the checkpoint's ``runner.pt``."""
        ...

    @property
    def fields(self) -> Sequence[str]:
        """The columns it writes (the caller's schema must name them)."""
        ...

    def record(self, episode: int, result: EpisodeResult, row: dict[str, Any]) -> None:
        """Update from a finished training episode and write this episode's columns into ``row``."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...


def _check_counts(**counts: int) -> None:
    for name, value in counts.items():
        if value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")


def find_checkpoint(out: Path) -> Path | None:
    """The run's latest complete checkpoint folder (``checkpoint/``, else ``checkpoint.old/``), or None."""
    for name in (CHECKPOINT, f"{CHECKPOINT}.old"):
        if (out / name / RUN_STATE).exists():
            return out / name
    return None


def run_loop(
    learner: Learner,
    out: Path,
    episodes: int,
    seed: int = 0,
    *,
    eval_every: int = 10,
    eval_episodes: int = 5,
    checkpoint_every: int = 1,
    fields: Sequence[str] = METRIC_FIELDS,
    recorders: Sequence[Recorder] = (),
    progress: Callable[[dict[str, Any]], None] | None = None,
    on_step: Callable[[str, int], None] | None = None,
    stop: int | None = None,
) -> list[dict[str, Any]]:
    """Train ``learner`` up to ``episodes`` episodes in ``out``, resuming from its checkpoint if it has one.

    ``stop`` pauses the run after that many episodes (with a checkpoint there); the run stays one of
    ``episodes`` (its evaluation schedule is the same, and the final evaluation waits for the last episode),
    so a later call without ``stop`` goes on as if it had never paused.
    ``progress(row)`` is called after every episode with its metrics row, ``on_step(phase, step)`` at every
    env step (phase ``"train"`` or ``"eval k/N"``), so a progress bar can move inside long episodes.
    Returns every row of the run (the resumed ones included).
    """
    _check_counts(
        episodes=episodes, eval_every=eval_every, eval_episodes=eval_episodes, checkpoint_every=checkpoint_every
    )
    if stop is not None and stop < 1:
        raise ValueError(f"stop must be >= 1 (episodes to train before pausing), got {stop}")
    missing = [f for r in recorders for f in r.fields if f not in fields]
    if missing:
        raise ValueError(f"the metrics fields do not name the recorders' columns {missing}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with hold_folder(out):  # a second process on the same folder is refused, naming this one
        return _run_loop(
            learner,
            out,
            episodes,
            seed,
            eval_every,
            eval_episodes,
            checkpoint_every,
            fields,
            recorders,
            progress,
            on_step,
            episodes if stop is None else min(stop, episodes),
        )


def _run_loop(
    learner: Learner,
    out: Path,
    episodes: int,
    seed: int,
    eval_every: int,
    eval_episodes: int,
    checkpoint_every: int,
    fields: Sequence[str],
    recorders: Sequence[Recorder],
    progress: Callable[[dict[str, Any]], None] | None,
    on_step: Callable[[str, int], None] | None,
    stop: int,
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    start, wall_offset, env_steps = 0, 0.0, 0
    checkpoint = find_checkpoint(out)
    if checkpoint is not None:
        state = load_checkpoint(checkpoint / RUN_STATE, "a run's")
        learner.load(checkpoint)
        for recorder in recorders:
            # A recorder added after the checkpoint was written gets an empty state (one that cannot start
            # from nothing, as the visitation grid, refuses it).
            recorder.load_state_dict(state.get(recorder.name, {}))
        # Rows recorded before a column existed get NaN there (the schema has grown; the CSV stays rectangular).
        rows = [{k: row.get(k, math.nan) for k in fields} for row in state["rows"]]
        start = state["episode"] + 1
        wall_offset, env_steps = state["wall_s"], state["env_steps"]
    writer = tensorboard_writer(out)
    started = time.perf_counter()
    for episode in range(start, stop):
        row: dict[str, Any] = {"episode": episode, "eval_return": math.nan, "eval_success": math.nan}
        if episode >= learner.random_episodes and (episode + 1) % eval_every == 0:
            seeds = evaluation_seeds(seed, episode, eval_episodes)
            results = [
                learner.evaluate(s, on_step=step_counter(f"eval {k + 1}/{len(seeds)}", on_step))
                for k, s in enumerate(seeds)
            ]
            row["eval_return"] = float(np.mean([r.ret for r in results]))
            row["eval_success"] = float(np.mean([r.success for r in results]))
        result = learner.train_episode(seed + episode, on_step=step_counter("train", on_step))
        env_steps += result.steps
        row.update(result.stats)
        row.update({"return": result.ret, "success": float(result.success), "env_steps": env_steps})
        row["wall_s"] = wall_offset + time.perf_counter() - started
        for recorder in recorders:
            recorder.record(episode, result, row)
        rows.append({k: row.get(k, math.nan) for k in fields})
        log_scalars(writer, rows[-1], episode)
        if (episode + 1) % checkpoint_every == 0 or episode + 1 in (stop, episodes):
            write_metrics(out / "metrics.csv", rows, list(fields))
            if writer is not None:
                writer.flush()
            state = plain_values(
                {
                    "rows": rows,
                    "episode": episode,
                    "wall_s": rows[-1]["wall_s"],
                    "env_steps": env_steps,
                    **{r.name: r.state_dict() for r in recorders},
                }
            )

            def fill(folder: Path, state: dict[str, Any] = state) -> None:
                learner.save(folder)
                torch.save(state, folder / RUN_STATE)  # written last: a folder with runner.pt is complete

            replace_folder(out / CHECKPOINT, fill)
        if progress is not None:
            progress(rows[-1])
    if writer is not None:
        writer.close()
    if stop == episodes > learner.random_episodes and not _final_evaluation_done(out, episodes):
        # The model as trained to the end (the evaluations in the rows come before their episode). It runs
        # after the last checkpoint, so a run extended later continues from the model before it.
        seeds = evaluation_seeds(seed, episodes, eval_episodes)
        results = [
            learner.evaluate(s, on_step=step_counter(f"final eval {k + 1}/{len(seeds)}", on_step))
            for k, s in enumerate(seeds)
        ]
        final = {
            "episodes": episodes,
            "eval_return": float(np.mean([r.ret for r in results])),
            "eval_success": float(np.mean([r.success for r in results])),
            "returns": [float(r.ret) for r in results],
            "seeds": seeds,
        }
        atomic_write_text(out / FINAL_EVALUATION, json.dumps(final, indent=2) + "\n")
    return rows


def _final_evaluation_done(out: Path, episodes: int) -> bool:
    path = out / FINAL_EVALUATION
    return path.exists() and json.loads(path.read_text()).get("episodes") == episodes


def read_final_evaluation(out: str | Path) -> dict[str, Any] | None:
    """The evaluation after a run's last training episode (``final_eval.json``), or None if it has none."""
    path = Path(out) / FINAL_EVALUATION
    if not path.exists():
        return None
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def tensorboard_writer(folder: Path) -> Any:
    """A SummaryWriter on ``folder/tensorboard``, or None when tensorboard is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is optional
        return None
    return SummaryWriter(str(folder / "tensorboard"))


def log_scalars(writer: Any, row: dict[str, Any], step: int) -> None:
    """Every finite float of a metrics row as a TensorBoard scalar (no-op without a writer)."""
    if writer is None:
        return
    for key, value in row.items():
        if key != "episode" and isinstance(value, float) and not math.isnan(value):
            writer.add_scalar(key, value, step)


ENV_MODULE = "env_module"
"""The key of a run's ``config.json`` that names the module to import for its env id to be registered
(``env_module``), so that evaluating the run needs no ``--import``."""
RECORDED_BEFORE_ENV_MODULE = ("tilted_envs",)
"""What a run folder written before ``ENV_MODULE`` existed may need imported: the runs of that time, this
repository's committed ones, were all of the tilted tasks."""


def env_module(env_id: str) -> str | None:
    """The module of ``env_id``'s registered entry point (``tilted_envs.tilted_pushing`` for the tilted tasks):
    importing it imports its package too, whose ``__init__`` (or the module itself) registers the env. None
    for an unregistered id or an entry point defined in a script (``__main__``, which no later process has).
    An id in Gymnasium's ``module:EnvId`` form names its module itself."""
    prefix = env_id.rpartition(":")[0]
    if prefix:
        return prefix
    try:
        entry = gym.spec(env_id).entry_point
    except gym.error.Error:
        return None
    module = entry.partition(":")[0] if isinstance(entry, str) else getattr(entry, "__module__", None)
    return module if module and module != "__main__" else None


def import_env_module(env_id: str, module: str | None) -> None:
    """Register ``env_id`` for a run that recorded ``module`` (its ``config.json``'s ``ENV_MODULE``): import
    it. A run recorded before the field existed (``module`` None) whose env is not registered gets each of
    ``RECORDED_BEFORE_ENV_MODULE`` tried instead (one that is not installed is skipped). An ImportError of a
    recorded module passes through: the run cannot be evaluated where its env's package is missing."""
    import importlib

    if module is not None:
        importlib.import_module(module)
        return
    if env_id.rpartition(":")[2] in gym.registry:
        return
    for fallback in RECORDED_BEFORE_ENV_MODULE:
        try:
            importlib.import_module(fallback)
        except ImportError:
            continue


@dataclass
class RunConfig:
    env_id: str
    episodes: int
    out: Path
    seed: int = 0
    eval_every: int = 10
    """Evaluate (intrinsic term off) before every training episode e with (e + 1) % eval_every == 0."""
    eval_episodes: int = 5
    """Episodes per evaluation; ``eval_return`` is their mean return, ``eval_success`` their success rate."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int | None = None


def run(
    config: RunConfig,
    agent_config: AgentConfig,
    progress: Callable[[dict[str, Any]], None] | None = None,
    on_step: Callable[[str, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Train an agent on ``config.env_id`` for ``config.episodes`` episodes in ``config.out`` (``run_loop``),
    resuming if it holds a checkpoint of the same settings (``check_same_run``)."""
    # Checked before anything is written or built (run_loop checks them again, for its other callers).
    _check_counts(episodes=config.episodes, eval_every=config.eval_every, eval_episodes=config.eval_episodes)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    if find_checkpoint(out) is not None:
        check_same_run(out, config, agent_config)
    kwargs = dict(config.env_kwargs)
    if config.max_episode_steps is not None:
        kwargs["max_episode_steps"] = config.max_episode_steps
    env = gym.make(config.env_id, **kwargs)
    # On resume, run_loop replaces this agent with the checkpoint's (whose config is the recorded one).
    learner = AgentLearner(env, Agent(env.observation_space, env.action_space, agent_config))
    if find_checkpoint(out) is None:
        recorded = {"run": _jsonable(config), "agent": agent_config.to_dict(), ENV_MODULE: env_module(config.env_id)}
        atomic_write_text(out / "config.json", json.dumps(recorded, indent=2))
    try:
        return run_loop(
            learner,
            out,
            config.episodes,
            config.seed,
            eval_every=config.eval_every,
            eval_episodes=config.eval_episodes,
            progress=progress,
            on_step=on_step,
        )
    finally:
        learner.close()


def check_same_run(out: Path, config: RunConfig, agent_config: AgentConfig) -> None:
    """Refuse to resume ``out`` with other settings than it was started with; the error names them.

    Everything but ``episodes`` (a run may be extended) and ``out`` must match: the env, its kwargs and
    episode limit, the seed, the evaluation interval, and every field of the agent's config.
    """
    recorded_path = out / "config.json"
    if not recorded_path.exists():
        return
    recorded = json.loads(recorded_path.read_text())
    mine = {"run": _jsonable(config), "agent": agent_config.to_dict()}
    # A setting added after the run was recorded counts as what the run did without it.
    # Where the env is defined is not a setting of the run.
    differ = changed_settings(recorded, mine, _ADDED_LATER, ignored=("run.episodes", "run.out", ENV_MODULE))
    if differ:
        raise ValueError(
            f"{out} holds a run with other settings ({describe_changes(differ)}); resume it with the same settings "
            "or choose another --out"
        )


_ADDED_LATER = {
    "run.eval_episodes": 1,
    "agent.objective.dimension_scale": "none",
    "agent.objective.dimension_scale_gain": 0.01,
    "agent.objective.information_dimensions": None,
}
"""Settings added to runs after runs were recorded without them, with what those runs did (one evaluation
episode; every dimension weighed as the distance does, and scored): the run loop's table for
``changed_settings``."""


def write_metrics(path: Path, rows: list[dict[str, Any]], fields: Sequence[str] = METRIC_FIELDS) -> None:
    """Write ``rows`` as ``metrics.csv`` with columns ``fields``, atomically (floats to 6 digits)."""

    def write(tmp: Path) -> None:
        with tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            for row in rows:
                w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})

    atomic_write(path, write)


def _jsonable(config: RunConfig) -> dict[str, Any]:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(config).items()}


def read_metrics(path: str | Path) -> list[dict[str, float]]:
    """``metrics.csv`` as a list of rows of floats."""
    with Path(path).open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
