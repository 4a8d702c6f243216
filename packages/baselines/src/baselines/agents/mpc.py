"""The two MPC agents: active inference (``ai``) and the same agent without the information term."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ai_agent import Agent
from ai_agent.config import AgentConfig
from ai_agent.loop import DIAGNOSTIC_FIELDS, run_episode
from baselines.agents.base import EpisodeResult
from baselines.imagined import add_imagined_markers
from tilted_envs import TiltedPushingEnv

__all__ = ["MPCTrainer"]

AGENT_FILE = "agent.pt"
DIAGNOSTICS = ("planning_hz", "fit_s", "model_loss", *DIAGNOSTIC_FIELDS)
"""The agent's per-episode statistics the bench keeps (see ``Agent.end_episode``)."""


class MPCTrainer:
    """Runs an :class:`ai_agent.Agent` episode by episode; ``config.objective.intrinsic`` picks the variant."""

    def __init__(self, task: str, config: AgentConfig, render_size: int = 320) -> None:
        self.task, self.render_size = task, render_size
        self.env = gym.make(task)
        self.agent = Agent(self.env.observation_space, self.env.action_space, config)

    def train_episode(self, seed: int) -> EpisodeResult:
        positions: list[np.ndarray] = []
        ret, success, steps, stats = run_episode(
            self.env, self.agent, seed, on_step=lambda info: positions.append(np.asarray(info["ball_position"]))
        )
        kept = {k: float(stats[k]) for k in DIAGNOSTICS if k in stats}
        mse = self.agent.last_prediction_mse
        if mse:
            # Observation rows 0 and 1 are the ball's table-frame x and y divided by the accessible half-extents.
            scale = np.asarray(_tilted(self.env).layout.accessible_half_extents, dtype=np.float64)
            for key, name in (("one_step", "model_error_1step_m"), ("horizon", "model_error_horizon_m")):
                kept[name] = float(np.sqrt(np.sum(mse[key][:2] * scale**2)))
        return EpisodeResult(ret, success, steps, positions, kept)

    def evaluate(self, seed: int, render: bool = False) -> EpisodeResult:
        env = self._render_env() if render else self.env
        positions: list[np.ndarray] = []
        frames: list[np.ndarray] = []

        def on_step(info: dict[str, Any]) -> None:
            positions.append(np.asarray(info["ball_position"]))
            if render:
                # Each frame: the plan that chose this step's action as each member imagines it, the real path.
                add_imagined_markers(env, self.agent, positions)
                frames.append(np.asarray(env.render()))

        ret, success, steps, stats = run_episode(env, self.agent, seed, evaluation=True, on_step=on_step)
        if render:
            env.close()
        return EpisodeResult(ret, success, steps, positions, {"planning_hz": float(stats["planning_hz"])}, frames)

    def _render_env(self) -> gym.Env:
        size = self.render_size
        return gym.make(self.task, render_mode="rgb_array", width=size, height=size)

    def save(self, folder: Path) -> None:
        self.agent.save(folder / AGENT_FILE)

    def load(self, folder: Path) -> None:
        self.agent = Agent.load(folder / AGENT_FILE, device=self.agent.config.device)

    def close(self) -> None:
        self.env.close()


def _tilted(env: gym.Env) -> TiltedPushingEnv:
    """The tilted task under the env's wrappers (the bench's MPC trainer records ball positions in metres)."""
    base = env.unwrapped
    if not isinstance(base, TiltedPushingEnv):
        raise TypeError(f"the bench's MPC trainer runs the tilted tasks, got {type(base).__name__}")
    return base
