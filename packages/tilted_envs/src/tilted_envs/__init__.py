"""Tilted-table ball-pushing tasks for Gymnasium, simulated in MuJoCo.

Importing the package registers ``TiltedPushing-v0`` and ``TiltedPushingMaze-v0``, and their goal-conditioned
forms ``TiltedPushingGoal-v0`` and ``TiltedPushingMazeGoal-v0`` (``Dict`` observations and ``compute_reward``
in the Gymnasium-Robotics convention, for Hindsight Experience Replay)::

    import gymnasium as gym
    import tilted_envs

    gym.register_envs(tilted_envs)  # a no-op that shows the import is used (Gymnasium 1.x's idiom)
    env = gym.make("TiltedPushingMaze-v0")

``gym.make("tilted_envs:TiltedPushingMaze-v0")`` works without the import. An id that is already registered
with another entry point, other kwargs or another episode limit is a conflict: the import raises
``gymnasium.error.RegistrationError`` rather than leave the other registration in place unnoticed.
"""

from __future__ import annotations

from typing import Any

from gymnasium.envs.registration import register, registry
from gymnasium.error import RegistrationError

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


def _register(env_id: str, entry_point: str, kwargs: dict[str, Any]) -> None:
    """Register ``env_id``; an identical registration (the module imported again) is kept, another raises."""
    existing = registry.get(env_id)
    if existing is None:
        register(
            id=env_id, entry_point=entry_point, max_episode_steps=EPISODE_STEPS, reward_threshold=None, kwargs=kwargs
        )
        return
    ours = (entry_point, kwargs, EPISODE_STEPS)
    theirs = (existing.entry_point, existing.kwargs, existing.max_episode_steps)
    if theirs != ours:
        raise RegistrationError(
            f"{env_id!r} is already registered with entry point {theirs[0]!r}, kwargs {theirs[1]!r} and "
            f"max_episode_steps {theirs[2]!r}; tilted_envs registers it with {ours[0]!r}, {ours[1]!r} and "
            f"{ours[2]!r}. Remove the other registration (gymnasium.registry.pop({env_id!r})) before importing "
            "tilted_envs"
        )


for _id, (_entry_point, _kwargs) in _ENVS.items():
    _register(_id, _entry_point, _kwargs)
