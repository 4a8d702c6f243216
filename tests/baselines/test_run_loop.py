"""One run loop for every agent: a scripted controller goes through ``run_loop`` as the bench's agents do."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

import tilted_envs  # noqa: F401  (registers the tasks)
from ai_agent.episodes import EpisodeResult, StepCallback, rollout
from ai_agent.loop import find_checkpoint, read_metrics, run_loop
from baselines.coverage import VisitationGrid, VisitationRecorder
from baselines.runner import METRIC_FIELDS, TIMING_FIELDS
from tilted_envs.scripted import ScriptedPusher

TASK = "TiltedPushing-v0"


class PolicyLearner:
    """A fixed ``policy(observation) -> action`` as a learner that learns nothing (the run loop's smallest
    learner): training and evaluation episodes are the same, and a checkpoint holds no files of its own."""

    random_episodes = 0

    def __init__(self, env: gym.Env, policy: Callable[[Any], Any]) -> None:
        self.env, self.policy = env, policy

    def train_episode(self, seed: int, on_step: StepCallback | None = None) -> EpisodeResult:
        return self.evaluate(seed, on_step=on_step)

    def evaluate(self, seed: int, render: bool = False, on_step: StepCallback | None = None) -> EpisodeResult:
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()
        infos: list[dict[str, Any]] = []

        def record(info: dict[str, Any]) -> None:
            infos.append(info)
            if on_step is not None:
                on_step(info)

        ret, success, steps = rollout(self.env, self.policy, seed, on_step=record)
        return EpisodeResult(ret, success, steps, {}, infos)

    def save(self, folder: Path) -> None:
        pass

    def load(self, folder: Path) -> None:
        pass

    def close(self) -> None:
        self.env.close()


def _scripted(folder: Path, episodes: int) -> list[dict[str, Any]]:
    env = gym.make(TASK)
    grid = VisitationGrid(env.unwrapped.layout.accessible_half_extents)
    visits = VisitationRecorder(grid, folder / "visits", snapshots={2, 4})
    learner = PolicyLearner(env, ScriptedPusher(env.unwrapped))
    return run_loop(
        learner, folder, episodes, seed=5, eval_every=2, eval_episodes=2, fields=METRIC_FIELDS, recorders=[visits]
    )


def _comparable(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: None if math.isnan(v) else v for k, v in r.items() if k not in TIMING_FIELDS} for r in rows]


def test_a_scripted_controller_runs_through_the_bench_s_loop_and_resumes_identically(tmp_path: Path) -> None:
    rows = _scripted(tmp_path / "straight", 4)
    assert [r["success"] for r in rows] == [1.0] * 4  # the controller reaches the target on every seed
    assert [r["eval_success"] for r in rows[1::2]] == [1.0, 1.0] and math.isnan(rows[0]["eval_success"])
    assert all(r["max_height"] >= 0.135 for r in rows)  # into the zone: its lower edge is at y = 0.135 m
    coverage = [r["coverage"] for r in rows]
    assert coverage == sorted(coverage) and coverage[0] > 0
    assert all(math.isnan(r["planning_hz"]) for r in rows)  # the schema is shared; a policy does not plan
    assert [r["env_steps"] for r in rows] == [30, 60, 90, 120]
    metrics = read_metrics(tmp_path / "straight" / "metrics.csv")
    assert list(metrics[0]) == METRIC_FIELDS and len(metrics) == 4
    final = np.load(tmp_path / "straight" / "visits" / "episode_000004.npy")
    assert final.sum() == 120 and (final > 0).mean() == pytest.approx(coverage[-1])

    # Stopped after 2 episodes and started again: the same rows, the grid restored from the checkpoint.
    _scripted(tmp_path / "resumed", 2)
    # ... also when the checkpoint was written before a column of today's schema existed.
    state_path = tmp_path / "resumed" / "checkpoint" / "runner.pt"
    state = torch.load(state_path, weights_only=False)
    state["rows"] = [{k: v for k, v in row.items() if k != "gradient_steps"} for row in state["rows"]]
    torch.save(state, state_path)
    assert find_checkpoint(tmp_path / "resumed") == tmp_path / "resumed" / "checkpoint"
    assert _comparable(_scripted(tmp_path / "resumed", 4)) == _comparable(rows)
    assert len(read_metrics(tmp_path / "resumed" / "metrics.csv")) == 4


def test_the_loop_refuses_a_schema_without_the_recorders_columns_and_bad_counts(tmp_path: Path) -> None:
    env = gym.make(TASK)
    visits = VisitationRecorder(VisitationGrid((0.2, 0.2)), tmp_path / "visits")
    learner = PolicyLearner(env, lambda obs: env.action_space.sample())
    missing = r"do not name the recorders' columns \['coverage', 'max_height', 'episode_max_height'\]"
    with pytest.raises(ValueError, match=missing):
        run_loop(learner, tmp_path, 1, recorders=[visits])
    with pytest.raises(ValueError, match="eval_episodes must be >= 1, got 0"):
        run_loop(learner, tmp_path, 1, eval_episodes=0)
    with pytest.raises(ValueError, match="checkpoint_every must be >= 1, got 0"):
        run_loop(learner, tmp_path, 1, checkpoint_every=0)
