"""Tilted-table ball-pushing tasks for Gymnasium, simulated in MuJoCo.

Importing the package registers ``TiltedPushing-v0`` and ``TiltedPushingMaze-v0``, and their goal-conditioned
forms ``TiltedPushingGoal-v0`` and ``TiltedPushingMazeGoal-v0`` (``Dict`` observations and ``compute_reward``
in the Gymnasium-Robotics convention, for Hindsight Experience Replay). The ``-v1`` ids of the same four
differ in one constant: a finger whose yaw servo holds against the ball's weight (``finger_yaw_inertia``; the
env class's *Version History* says why)::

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
from tilted_envs.tilted_pushing import STIFF_FINGER_YAW_INERTIA, TiltedPushingEnv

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

_V0 = {
    "TiltedPushing": ("tilted_envs.tilted_pushing:TiltedPushingEnv", {"layout": "plain"}),
    "TiltedPushingMaze": ("tilted_envs.tilted_pushing:TiltedPushingEnv", {"layout": "maze"}),
    "TiltedPushingGoal": ("tilted_envs.goal:TiltedPushingGoalEnv", {"layout": "plain"}),
    "TiltedPushingMazeGoal": ("tilted_envs.goal:TiltedPushingGoalEnv", {"layout": "maze"}),
}
_ENVS = {f"{name}-v0": spec for name, spec in _V0.items()} | {
    f"{name}-v1": (entry_point, {**kwargs, "finger_yaw_inertia": STIFF_FINGER_YAW_INERTIA})
    for name, (entry_point, kwargs) in _V0.items()
}
#: The goal-conditioned id of each task.
GOAL_TASKS = {
    f"{task}-{version}": f"{goal}-{version}"
    for task, goal in (("TiltedPushing", "TiltedPushingGoal"), ("TiltedPushingMaze", "TiltedPushingMazeGoal"))
    for version in ("v0", "v1")
}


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
