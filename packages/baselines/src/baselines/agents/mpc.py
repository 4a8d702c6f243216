"""The two MPC agents: active inference (``ai``) and the same agent without the information term."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ai_agent import Agent
from ai_agent.config import AgentConfig
from ai_agent.episodes import AgentLearner, EpisodeResult, StepCallback
from baselines.imagined import add_imagined_markers
from tilted_envs import TiltedPushingEnv

__all__ = ["MPCTrainer"]


class MPCTrainer(AgentLearner):
    """An :class:`ai_agent.Agent` on a tilted task (``config.objective.intrinsic`` picks the variant).

    What it adds to ``AgentLearner``: the model's held-out ball error in metres (``model_error_1step_m``,
    ``model_error_horizon_m``), and evaluation frames with each member's imagined ball path drawn.
    """

    def __init__(self, task: str, config: AgentConfig, render_size: int = 320) -> None:
        self.task, self.render_size = task, render_size
        env = gym.make(task)
        super().__init__(
            env,
            Agent(env.observation_space, env.action_space, config),
            render_env=lambda: gym.make(task, render_mode="rgb_array", width=render_size, height=render_size),
            on_frame=_draw_imagined,
        )
        # Observation rows 0 and 1 are the ball's table-frame x and y divided by the accessible half-extents.
        self._ball_scale = np.asarray(_tilted(env).layout.accessible_half_extents, dtype=np.float64)

    def train_episode(self, seed: int, on_step: StepCallback | None = None) -> EpisodeResult:
        result = super().train_episode(seed, on_step)
        mse = self.agent.last_prediction_mse
        if mse:
            for key, name in (("one_step", "model_error_1step_m"), ("horizon", "model_error_horizon_m")):
                result.stats[name] = float(np.sqrt(np.sum(mse[key][:2] * self._ball_scale**2)))
        return result


def _draw_imagined(env: gym.Env, learner: AgentLearner, infos: list[dict[str, Any]]) -> None:
    # Each frame: the plan that chose this step's action as each member imagines it, and the real path.
    add_imagined_markers(env, learner.agent, [np.asarray(info["ball_position"]) for info in infos])


def _tilted(env: gym.Env) -> TiltedPushingEnv:
    """The tilted task under the env's wrappers (the bench's MPC trainer records ball positions in metres)."""
    base = env.unwrapped
    if not isinstance(base, TiltedPushingEnv):
        raise TypeError(f"the bench's MPC trainer runs the tilted tasks, got {type(base).__name__}")
    return base
