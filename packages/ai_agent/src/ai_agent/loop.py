"""Run an agent on any Gymnasium environment: episodes, evaluations, metrics, checkpoints, resume.

Per training episode the loop writes one row of ``metrics.csv`` (and TensorBoard scalars when
``tensorboard`` is installed): return, success (from ``info["is_success"]`` when the env reports it),
evaluation return and success (every ``eval_every`` episodes, intrinsic term off), planning rate and
time, fitting time and model loss. After every episode it checkpoints the agent, the episode index and
the metrics so far, atomically; ``run`` on the same ``out`` folder resumes from there, and its metrics
then equal those of an uninterrupted run with the same seed (every episode resets the env with
``seed + episode``, and the agent's random generators are part of the checkpoint).
"""

from __future__ import annotations

import csv
import functools
import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ai_agent.agent import Agent
from ai_agent.config import AgentConfig
from ai_agent.files import atomic_write

__all__ = [
    "DIAGNOSTIC_FIELDS",
    "EVAL_SEED_OFFSET",
    "METRIC_FIELDS",
    "RunConfig",
    "evaluate",
    "evaluation_seeds",
    "log_scalars",
    "read_metrics",
    "rollout",
    "run",
    "run_episode",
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
CHECKPOINT = "checkpoint.pt"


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


EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episodes never share a reset seed with training episodes (``seed + e``, e < 10^6)."""


def evaluation_seeds(seed: int, episode: int, count: int) -> list[int]:
    """The reset seeds of the ``count`` evaluation episodes before training episode ``episode``.

    The first is ``seed + 1_000_000 + episode`` (what single-episode evaluations always used, so that runs
    made with one evaluation episode stay reproducible); the k-th adds k * 10^7, beyond any episode index.
    """
    return [seed + EVAL_SEED_OFFSET + episode + 10 * EVAL_SEED_OFFSET * k for k in range(count)]


def evaluate(
    env: gym.Env, agent: Agent, seeds: list[int], on_step: Callable[[str, int], None] | None = None
) -> tuple[float, float]:
    """Mean return and success rate of evaluation episodes (information term off) from ``seeds``.

    ``on_step(phase, step)`` is told of every step (phase ``"eval k/N"``), e.g. for a progress bar.
    """
    results = [
        run_episode(env, agent, s, evaluation=True, on_step=_step_counter(f"eval {k + 1}/{len(seeds)}", on_step))
        for k, s in enumerate(seeds)
    ]
    return float(np.mean([r[0] for r in results])), float(np.mean([r[1] for r in results]))


def rollout(
    env: gym.Env,
    policy: Callable[[Any], Any],
    seed: int,
    on_step: Callable[[dict[str, Any]], None] | None = None,
    on_transition: Callable[[Any, Any, float, Any], None] | None = None,
) -> tuple[float, bool, int]:
    """One episode of ``policy(observation) -> action`` from ``env.reset(seed=seed)``: (return, success, steps).

    The one episode loop of the packages (the agent's, the bench's SAC evaluations): ``on_transition(obs,
    action, reward, next_obs)`` sees every transition, ``on_step(info)`` every step's info (e.g. to record
    task-specific quantities); success is ``info["is_success"]`` at some step.
    """
    obs, _ = env.reset(seed=seed)
    total, success, steps, done = 0.0, False, 0, False
    while not done:
        action = policy(obs)
        next_obs, reward, terminated, truncated, info = env.step(action)
        if on_transition is not None:
            on_transition(obs, action, float(reward), next_obs)
        total += float(reward)
        success |= bool(info.get("is_success", False))
        if on_step is not None:
            on_step(info)
        steps += 1
        obs, done = next_obs, terminated or truncated
    return total, success, steps


def run_episode(
    env: gym.Env,
    agent: Agent,
    seed: int,
    evaluation: bool = False,
    on_step: Callable[[dict[str, Any]], None] | None = None,
) -> tuple[float, bool, int, dict[str, float]]:
    """One episode of the agent (``rollout`` with ``act`` and ``observe``); returns (return, success, steps,
    the agent's end-of-episode statistics)."""

    def observe(obs: Any, action: Any, reward: float, next_obs: Any) -> None:
        agent.observe(obs, action, reward, next_obs, evaluation=evaluation)

    total, success, steps = rollout(
        env, lambda obs: agent.act(obs, evaluation=evaluation), seed, on_step=on_step, on_transition=observe
    )
    return total, success, steps, agent.end_episode(evaluation=evaluation)


def _step_counter(phase: str, callback: Callable[[str, int], None] | None) -> Callable[[dict[str, Any]], None] | None:
    """An ``on_step(info)`` for ``run_episode`` that tells ``callback(phase, step)`` the step's number."""
    if callback is None:
        return None
    steps = itertools.count(1)
    return lambda info: callback(phase, next(steps))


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


def run(
    config: RunConfig,
    agent_config: AgentConfig,
    progress: Callable[[dict[str, Any]], None] | None = None,
    on_step: Callable[[str, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Train ``config.episodes`` episodes (resuming from ``config.out`` if it holds a checkpoint).

    ``progress(row)`` is called after every episode with its metrics row, ``on_step(phase, step)`` at every
    env step (phase ``"train"`` or ``"eval k/N"``), so a progress bar can move inside long episodes.
    """
    if config.episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {config.episodes}")
    if config.eval_every < 1:
        raise ValueError(f"eval_every must be >= 1, got {config.eval_every}")
    if config.eval_episodes < 1:
        raise ValueError(f"eval_episodes must be >= 1, got {config.eval_episodes}")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    if (out / CHECKPOINT).exists():
        check_same_run(out, config, agent_config)
    kwargs = dict(config.env_kwargs)
    if config.max_episode_steps is not None:
        kwargs["max_episode_steps"] = config.max_episode_steps
    env = gym.make(config.env_id, **kwargs)
    checkpoint = out / CHECKPOINT
    rows: list[dict[str, Any]] = []
    start_episode, wall_offset, env_steps = 0, 0.0, 0
    if checkpoint.exists():
        state = torch.load(checkpoint, map_location=agent_config.device, weights_only=False)
        agent = Agent(env.observation_space, env.action_space, AgentConfig.from_dict(state["agent"]["config"]))
        agent.load_state_dict(state["agent"])
        rows, start_episode = state["rows"], state["episode"] + 1
        wall_offset, env_steps = state["wall_s"], state["env_steps"]
    else:
        agent = Agent(env.observation_space, env.action_space, agent_config)
        (out / "config.json").write_text(
            json.dumps({"run": _jsonable(config), "agent": agent_config.to_dict()}, indent=2)
        )
    writer = tensorboard_writer(out)
    started = time.perf_counter()
    for episode in range(start_episode, config.episodes):
        row: dict[str, Any] = {"episode": episode, "eval_return": math.nan, "eval_success": math.nan}
        if episode >= agent.config.random_episodes and (episode + 1) % config.eval_every == 0:
            seeds = evaluation_seeds(config.seed, episode, config.eval_episodes)
            eval_return, eval_success = evaluate(env, agent, seeds, on_step)
            row.update(eval_return=eval_return, eval_success=eval_success)
        ret, success, steps, stats = run_episode(
            env, agent, config.seed + episode, on_step=_step_counter("train", on_step)
        )
        env_steps += steps
        row.update(
            env_steps=env_steps,
            wall_s=wall_offset + time.perf_counter() - started,
            success=float(success),
            **{"return": ret},
            **{k: stats.get(k, math.nan) for k in METRIC_FIELDS if k in stats},
        )
        rows.append({k: row.get(k, math.nan) for k in METRIC_FIELDS})
        write_metrics(out / "metrics.csv", rows)
        log_scalars(writer, rows[-1], episode)
        if writer is not None:
            writer.flush()
        state = {
            "agent": {
                "observation_space": env.observation_space,
                "action_space": env.action_space,
                **agent.state_dict(),
            },
            "rows": rows,
            "episode": episode,
            "env_steps": env_steps,
            "wall_s": rows[-1]["wall_s"],
        }
        atomic_write(checkpoint, functools.partial(torch.save, state))
        if progress is not None:
            progress(rows[-1])
    if writer is not None:
        writer.close()
    env.close()
    return rows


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
    mine = json.loads(json.dumps(mine))  # tuples as the lists they were written as
    # A setting added after the run was recorded counts as what the run did without it.
    theirs, ours = {**_ADDED_LATER, **_flat(recorded)}, _flat(mine)
    ignored = {"run.episodes", "run.out"}
    differ = sorted(k for k in (set(theirs) | set(ours)) - ignored if theirs.get(k) != ours.get(k))
    if differ:
        shown = ", ".join(f"{k}: {theirs.get(k)!r} there, {ours.get(k)!r} now" for k in differ[:6])
        more = f" and {len(differ) - 6} more" if len(differ) > 6 else ""
        raise ValueError(
            f"{out} holds a run with other settings ({shown}{more}); resume it with the same settings "
            "or choose another --out"
        )


_ADDED_LATER = {"run.eval_episodes": 1}


def _flat(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def write_metrics(path: Path, rows: list[dict[str, Any]], fields: list[str] = METRIC_FIELDS) -> None:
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
