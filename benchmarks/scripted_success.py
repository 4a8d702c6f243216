"""Success rates of the scripted, model-free controllers over 100 seeded resets (the original's: docs/environment.md).

    python benchmarks/scripted_success.py [--episodes 100]

The last line is one JSON object: {"<task> rotation=<on|off> <controller>": {"success": ..., "first_step_median": ...}}.
"""

from __future__ import annotations

import argparse
import json
import statistics

import gymnasium as gym

import tilted_envs  # noqa: F401
from tilted_envs.scripted import ScriptedPusher, WaypointPusher, success_rate

CASES = [
    ("TiltedPushing-v0", True, ScriptedPusher),
    ("TiltedPushing-v0", False, ScriptedPusher),
    ("TiltedPushingMaze-v0", True, WaypointPusher),
    ("TiltedPushingMaze-v0", False, WaypointPusher),
    ("TiltedPushingMaze-v0", True, ScriptedPusher),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    results = {}
    for task, rotation, controller in CASES:
        env = gym.make(task, finger_rotation=rotation)
        rate, first = success_rate(env, controller(env.unwrapped), episodes=args.episodes)
        key = f"{task} rotation={'on' if rotation else 'off'} {controller.__name__}"
        median = statistics.median(first) if first else None
        results[key] = {"success": rate, "first_step_median": median}
        print(f"{key:55s} success {rate:6.1%}  first success at step {median}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
