"""A model-free scripted controller solves the tasks at 4 Hz (docs/environment.md): floors for the measured rates.

Measured with `python benchmarks/scripted_success.py` (100 seeded resets each): 100 % with rotation on
TiltedPushing-v0, 100 % for the waypoint version on the Maze, 46 % for the straight push without rotation,
0 % for the plain controller on the Maze. The floors below leave a margin under those figures.
"""

from __future__ import annotations

import gymnasium as gym
import pytest

from tilted_envs.scripted import ScriptedPusher, WaypointPusher, success_rate


@pytest.mark.slow
@pytest.mark.parametrize(
    ("task", "rotation", "controller", "floor", "ceiling"),
    [
        ("TiltedPushing-v0", True, ScriptedPusher, 0.90, 1.0),
        ("TiltedPushing-v0", False, ScriptedPusher, 0.35, 1.0),
        ("TiltedPushingMaze-v0", True, WaypointPusher, 0.90, 1.0),
        # Without the waypoints the ball falls into the central hole: the Maze needs a path.
        ("TiltedPushingMaze-v0", True, ScriptedPusher, 0.0, 0.10),
    ],
)
def test_scripted_success_rate(task: str, rotation: bool, controller: type, floor: float, ceiling: float) -> None:
    env = gym.make(task, finger_rotation=rotation)
    rate, first = success_rate(env, controller(env.unwrapped), episodes=100)
    assert floor <= rate <= ceiling, f"{task} rotation={rotation} {controller.__name__}: {rate:.2f}"
    if rate > 0:
        assert max(first) < 30
