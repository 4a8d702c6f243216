"""A tiny continuous-control task for the agent's tests: drive a point on a line to x = 1.

Observation (x, v), action a in [-1, 1]: v' = a / 2, x' = x + 0.25 v'; reward -(x' - 1)^2; 12 steps.
Random actions return about -11; driving straight to the goal about -2.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class LineEnv(gym.Env):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-5.0, 5.0, (2,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._x = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(-0.1, 0.1))
        return np.array([self._x, 0.0], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        v = float(np.clip(action, -1.0, 1.0)[0]) / 2.0
        self._x += 0.25 * v
        reward = -((self._x - 1.0) ** 2)
        return np.array([self._x, v], dtype=np.float32), reward, False, False, {"is_success": abs(self._x - 1) < 0.05}


ENV_ID = "AiAgentTestLine-v0"
if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=LineEnv, max_episode_steps=12)


class SparseGoalEnv(gym.Env):
    """A sparse goal at the end of an unrewarded, costly path: a point starts at the wall x = 0 of [0, 1].

    Observation (x,), action a in [-1, 1]: x' = clip(x + 0.1 a, 0, 1); reward -0.1 a^2 (an action cost, as in
    many Gymnasium tasks) plus 1 while x' >= 0.5; 20 steps. Reaching the goal takes 5 full-speed steps
    through states that pay only the cost; random actions rarely get there, and an agent that maximizes the
    return it has seen keeps still.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}
    goal = 0.5

    def __init__(self) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, (1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._x = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(0.0, 0.05))
        return np.array([self._x], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        a = float(np.clip(action, -1.0, 1.0)[0])
        self._x = float(np.clip(self._x + 0.1 * a, 0.0, 1.0))
        reached = self._x >= self.goal
        reward = -0.1 * a**2 + float(reached)
        return np.array([self._x], dtype=np.float32), reward, False, False, {"is_success": reached}


SPARSE_ENV_ID = "AiAgentTestSparseGoal-v0"
if SPARSE_ENV_ID not in gym.registry:
    gym.register(SPARSE_ENV_ID, entry_point=SparseGoalEnv, max_episode_steps=20)


class BrokenSensorEnv(LineEnv):
    """``LineEnv`` whose sensor fails at the fourth step of every episode: the observation turns NaN.

    A failure that only training finds (the spaces and settings are fine), for the command line's tests.
    """

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        self._steps = 0
        return super().reset(seed=seed, options=options)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = super().step(action)
        self._steps += 1
        if self._steps == 4:
            obs = np.full_like(obs, np.nan)
        return obs, reward, terminated, truncated, info


BROKEN_ENV_ID = "AiAgentTestBrokenSensor-v0"
if BROKEN_ENV_ID not in gym.registry:
    gym.register(BROKEN_ENV_ID, entry_point=BrokenSensorEnv, max_episode_steps=12)
