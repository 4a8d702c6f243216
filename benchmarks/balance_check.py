"""Whether a ball resting off the centre of the finger's face stays there, in each task version.

    python benchmarks/balance_check.py [--steps 30]

From the start row (ball at y = -0.15 m, the finger 3 cm below at x = 0, at rest, reset seed 1) the ball is
placed 0-15 mm off the face's centre and two constant plans run for an episode: *hold* (action 0) and
*push* (full speed up the table). The table gives the ball's y at the end (m; held on the face: -0.156,
carried to the top: +0.210, fallen to the bottom wall: -0.245) and the finger's largest |yaw| (degrees).
A last row gives the finger's yaw after one step of a 0.6 rad/s yaw command (rad; 0.15 if it tracks exactly).

The last line is one JSON object: {"<task>": {"<plan> <offset mm>": [end y, max |yaw| deg], "yaw step": rad}}.
"""

from __future__ import annotations

import argparse
import json
import math

import gymnasium as gym
import numpy as np

import tilted_envs  # noqa: F401  (registers the tasks)

TASKS = ("TiltedPushing-v0", "TiltedPushing-v1")
OFFSETS_MM = (0, 2, 5, 8, 10, 15)
PLANS = {"hold": 0.0, "push": 1.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=30, help="steps per plan (an episode: 30)")
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    results: dict[str, dict[str, object]] = {}
    print(f"ball y after {args.steps} steps (m) / the finger's largest |yaw| (deg), by offset off the face's centre")
    print(f"{'task':18s} {'plan':5s} " + " ".join(f"{f'{mm} mm':>15s}" for mm in OFFSETS_MM))
    for task in TASKS:
        env = gym.make(task).unwrapped
        out: dict[str, object] = {}
        for plan, push in PLANS.items():
            cells = []
            for mm in OFFSETS_MM:
                options = {"ball_position": (mm / 1000, -0.15), "finger_position": (0.0, -0.18)}
                env.reset(seed=1, options=options)
                max_yaw = 0.0
                for _ in range(args.steps):
                    env.step(np.array([0.0, push, 0.0]))
                    max_yaw = max(max_yaw, abs(float(env.finger_state()[0][2])))
                end_y = float(env.ball_position_3d()[1])
                out[f"{plan} {mm}"] = [end_y, math.degrees(max_yaw)]
                cells.append(f"{end_y:+.3f} / {math.degrees(max_yaw):.2f}")
            print(f"{task:18s} {plan:5s} " + " ".join(f"{c:>15s}" for c in cells))
        env.reset(seed=1)
        env.step(np.array([0.0, 0.0, 0.2]))
        out["yaw step"] = float(env.finger_state()[0][2])
        print(f"{task:18s} yaw after one step at 0.6 rad/s: {out['yaw step']:.4f} rad (exact: 0.1500)")
        results[task] = out
        env.close()
    print(json.dumps(results))


if __name__ == "__main__":
    main()
