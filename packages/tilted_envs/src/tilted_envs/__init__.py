"""Tilted-table ball-pushing tasks for Gymnasium, simulated in MuJoCo.

Importing the package registers ``TiltedPushing-v0`` and ``TiltedPushingMaze-v0``, and their goal-conditioned
forms ``TiltedPushingGoal-v0`` and ``TiltedPushingMazeGoal-v0`` (``Dict`` observations and ``compute_reward``
in the Gymnasium-Robotics convention, for Hindsight Experience Replay)::

    import gymnasium as gym
    import tilted_envs  # noqa: F401  (registers the ids)

    env = gym.make("TiltedPushingMaze-v0")

``gym.make("tilted_envs:TiltedPushingMaze-v0")`` works without the import.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from tilted_envs.goal import TiltedPushingGoalEnv
from tilted_envs.layouts import Rect, TableLayout, maze_layout, plain_layout
from tilted_envs.tilted_pushing import TiltedPushingEnv

__all__ = [
    "GOAL_TASKS",
    "Rect",
    "TableLayout",
    "TiltedPushingEnv",
    "TiltedPushingGoalEnv",
    "__version__",
    "maze_layout",
    "plain_layout",
]
__version__ = "0.1.0"

#: Episode length of both tasks: 30 control steps of 0.25 s.
EPISODE_STEPS = 30

_ENVS = {
    "TiltedPushing-v0": ("tilted_envs.tilted_pushing:TiltedPushingEnv", {"layout": "plain"}),
    "TiltedPushingMaze-v0": ("tilted_envs.tilted_pushing:TiltedPushingEnv", {"layout": "maze"}),
    "TiltedPushingGoal-v0": ("tilted_envs.goal:TiltedPushingGoalEnv", {"layout": "plain"}),
    "TiltedPushingMazeGoal-v0": ("tilted_envs.goal:TiltedPushingGoalEnv", {"layout": "maze"}),
}
#: The goal-conditioned id of each task.
GOAL_TASKS = {"TiltedPushing-v0": "TiltedPushingGoal-v0", "TiltedPushingMaze-v0": "TiltedPushingMazeGoal-v0"}

for _id, (_entry_point, _kwargs) in _ENVS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point=_entry_point,
            max_episode_steps=EPISODE_STEPS,
            reward_threshold=None,
            kwargs=_kwargs,
        )
