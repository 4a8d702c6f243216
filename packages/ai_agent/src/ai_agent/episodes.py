"""Episodes: the one episode loop of the packages, and what the run loop asks of any learner.

``rollout`` plays one episode of any ``policy(observation) -> action``; every agent's episodes go through
it (ours, SAC's evaluations, a scripted controller). A :class:`Learner` is what ``ai_agent.loop.run_loop``
trains, evaluates and checkpoints: :class:`AgentLearner` is this package's agent on an env, and the
bench's SAC learner is another.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from ai_agent.agent import Agent

__all__ = [
    "AGENT_FILE",
    "EVAL_SEED_OFFSET",
    "GIF_SEED_OFFSET",
    "HELD_OUT_SEED",
    "AgentLearner",
    "EpisodeResult",
    "Learner",
    "StepCallback",
    "evaluation_seeds",
    "recording_steps",
    "rollout",
    "run_episode",
    "step_counter",
]

StepCallback = Callable[[dict[str, Any]], None]
"""Told of every env step's ``info`` (to record task quantities, render a frame, move a progress bar)."""
AGENT_FILE = "agent.pt"
"""The agent's file in a checkpoint folder (``Agent.save``'s format)."""
EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episodes never share a reset seed with training episodes (``seed + e``, e < 10^6)."""
GIF_SEED_OFFSET = 2_000_000
"""The recorded evaluation episode of a run (the bench's ``eval.gif``, ``python -m baselines.imagined``)
resets with ``seed + GIF_SEED_OFFSET``: a seed that neither training nor the loop's evaluations use."""
HELD_OUT_SEED = 3_000_000
"""The evaluate commands' first reset seed (episode k: ``HELD_OUT_SEED + k``), beyond the seeds of training,
of the loop's evaluations and of the recorded episode, so that what they measure is held out."""


def evaluation_seeds(seed: int, episode: int, count: int) -> list[int]:
    """The reset seeds of the ``count`` evaluation episodes before training episode ``episode``.

    The first is ``seed + 1_000_000 + episode`` (what single-episode evaluations always used, so that runs
    made with one evaluation episode stay reproducible); the k-th adds k * 10^7, beyond any episode index.
    """
    return [seed + EVAL_SEED_OFFSET + episode + 10 * EVAL_SEED_OFFSET * k for k in range(count)]


@dataclass
class EpisodeResult:
    """One episode as the run loop records it.

    ``success``: ``info["is_success"]`` (or what the learner defines as the task's success) at some step.
    ``stats``: the learner's per-episode numbers; those named in the run's metrics schema become columns.
    ``infos``: every step's ``info``, for recorders (the bench's visitation grid reads ``ball_position``).
    """

    ret: float
    success: bool
    steps: int
    stats: dict[str, float] = field(default_factory=dict)
    infos: list[dict[str, Any]] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)


class Learner(Protocol):
    """What ``run_loop`` trains: it owns the episodes' order and seeds, the metrics and the checkpoints."""

    env: gym.Env
    """An env of the task (evaluations run on it; recorders may read its layout)."""

    @property
    def random_episodes(self) -> int:
        """Leading training episodes that act at random: no evaluation is made before they are over."""
        ...

    def train_episode(self, seed: int, on_step: StepCallback | None = None) -> EpisodeResult:
        """One training episode from ``reset(seed=seed)``, learning from it."""
        ...

    def evaluate(self, seed: int, render: bool = False, on_step: StepCallback | None = None) -> EpisodeResult:
        """One evaluation episode (no exploration bonus / deterministic policy); its frames if ``render``."""
        ...

    def save(self, folder: Path) -> None:
        """Write everything needed to continue exactly from here into ``folder`` (which exists)."""
        ...

    def load(self, folder: Path) -> None:
        """Continue from ``save``'s files."""
        ...

    def close(self) -> None: ...


def rollout(
    env: gym.Env,
    policy: Callable[[Any], Any],
    seed: int,
    on_step: StepCallback | None = None,
    on_transition: Callable[[Any, Any, float, Any], None] | None = None,
) -> tuple[float, bool, int]:
    """One episode of ``policy(observation) -> action`` from ``env.reset(seed=seed)``: (return, success, steps).

    ``on_transition(obs, action, reward, next_obs)`` sees every transition, ``on_step(info)`` every step's
    info; success is ``info["is_success"]`` at some step.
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
    env: gym.Env, agent: Agent, seed: int, evaluation: bool = False, on_step: StepCallback | None = None
) -> tuple[float, bool, int, dict[str, float]]:
    """One episode of the agent (``rollout`` with ``act`` and ``observe``); returns (return, success, steps,
    the agent's end-of-episode statistics)."""

    def observe(obs: Any, action: Any, reward: float, next_obs: Any) -> None:
        agent.observe(obs, action, reward, next_obs, evaluation=evaluation)

    total, success, steps = rollout(
        env, lambda obs: agent.act(obs, evaluation=evaluation), seed, on_step=on_step, on_transition=observe
    )
    return total, success, steps, agent.end_episode(evaluation=evaluation)


def step_counter(phase: str, callback: Callable[[str, int], None] | None) -> StepCallback | None:
    """An ``on_step(info)`` that tells ``callback(phase, step)`` the step's number (for progress bars)."""
    if callback is None:
        return None
    steps = itertools.count(1)
    return lambda info: callback(phase, next(steps))


def recording_steps(
    env: gym.Env,
    render: bool,
    on_step: StepCallback | None = None,
    before_frame: Callable[[list[dict[str, Any]]], None] | None = None,
) -> tuple[StepCallback, list[dict[str, Any]], list[np.ndarray]]:
    """The ``on_step`` of an evaluation episode of any learner, and the lists it fills: every step's info
    and, with ``render``, a frame of ``env`` after each step (``before_frame(infos)`` is called first: the
    bench draws the imagined paths there); then ``on_step(info)``."""
    infos: list[dict[str, Any]] = []
    frames: list[np.ndarray] = []

    def each_step(info: dict[str, Any]) -> None:
        infos.append(info)
        if render:
            if before_frame is not None:
                before_frame(infos)
            frames.append(np.asarray(env.render()))
        if on_step is not None:
            on_step(info)

    return each_step, infos, frames


def _recording(infos: list[dict[str, Any]], then: StepCallback | None) -> StepCallback:
    def on_step(info: dict[str, Any]) -> None:
        infos.append(info)
        if then is not None:
            then(info)

    return on_step


class AgentLearner:
    """An :class:`ai_agent.Agent` learning on ``env``, episode by episode (evaluations: information term off).

    Evaluation frames are rendered by ``render_env`` (an env of the same task with
    ``render_mode="rgb_array"``), given when ``evaluate(..., render=True)`` is wanted; ``on_frame(env)`` is
    called before each frame is taken (the bench draws the imagined paths there).
    """

    def __init__(
        self,
        env: gym.Env,
        agent: Agent,
        render_env: Callable[[], gym.Env] | None = None,
        on_frame: Callable[[gym.Env, AgentLearner, list[dict[str, Any]]], None] | None = None,
    ) -> None:
        self.env, self.agent = env, agent
        self._render_env, self._on_frame = render_env, on_frame

    @property
    def random_episodes(self) -> int:
        return self.agent.config.random_episodes

    def train_episode(self, seed: int, on_step: StepCallback | None = None) -> EpisodeResult:
        infos: list[dict[str, Any]] = []
        ret, success, steps, stats = run_episode(self.env, self.agent, seed, on_step=_recording(infos, on_step))
        return EpisodeResult(ret, success, steps, dict(stats), infos)

    def evaluate(self, seed: int, render: bool = False, on_step: StepCallback | None = None) -> EpisodeResult:
        env = self.env
        if render:
            if self._render_env is None:
                raise ValueError("this learner was made without a render_env: it cannot render its evaluations")
            env = self._render_env()
        on_frame = self._on_frame
        before_frame = None if on_frame is None else (lambda infos: on_frame(env, self, infos))
        record, infos, frames = recording_steps(env, render, on_step, before_frame)
        ret, success, steps, stats = run_episode(env, self.agent, seed, evaluation=True, on_step=record)
        if render:
            env.close()
        return EpisodeResult(ret, success, steps, {"planning_hz": float(stats["planning_hz"])}, infos, frames)

    def save(self, folder: Path) -> None:
        self.agent.save(folder / AGENT_FILE)

    def save_policy(self, folder: Path) -> None:
        """The agent as it evaluates, without its training state (``Agent.save_policy``): what a finished run
        publishes. ``load`` reads it too, into a learner that evaluates only."""
        self.agent.save_policy(folder / AGENT_FILE)

    def load(self, folder: Path) -> None:
        self.agent = Agent.load(folder / AGENT_FILE, device=self.agent.config.device)

    def close(self) -> None:
        self.env.close()
