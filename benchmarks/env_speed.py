"""Environment speed: env steps per second against the same MuJoCo model stepped raw.

    python benchmarks/env_speed.py [--steps 2000] [--repeats 8]

For each task it times `env.step` through `gymnasium.make` (wrappers included) with uniform random
actions and resets whenever an episode ends, then, in the same process and right after, the same model
stepped with `mujoco.mj_step(model, data, nstep=substeps)` for the same simulated time (control set once
per step, as the env does). The ratio (env / raw) says how much the Python layer costs: 1.0 is free.
Timings alternate between the two several times and keep the best of each, since the machine is shared.

The last line is one JSON object:
{"TiltedPushing-v0": {"steps_per_s": ..., "raw_steps_per_s": ..., "ratio": ...}, "TiltedPushingMaze-v0": {...}}
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import mujoco
import numpy as np

import tilted_envs  # noqa: F401

TASKS = ("TiltedPushing-v0", "TiltedPushingMaze-v0")


def time_env(env: gym.Env, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def time_raw(env: gym.Env, actions: np.ndarray) -> float:
    unwrapped = env.unwrapped
    model, data, nstep = unwrapped.model, unwrapped.data, unwrapped.frame_skip
    scale = unwrapped._action_scale
    env.reset(seed=0)
    start = time.perf_counter()
    for k, a in enumerate(actions):
        data.ctrl[:] = a * scale
        mujoco.mj_step(model, data, nstep=nstep)
        if (k + 1) % 30 == 0:
            mujoco.mj_resetData(model, data)
    return len(actions) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help="control steps per timing")
    parser.add_argument("--repeats", type=int, default=8)
    args = parser.parse_args()
    results = {}
    for task in TASKS:
        env = gym.make(task)
        env.action_space.seed(0)
        actions = np.stack([env.action_space.sample() for _ in range(args.steps)])
        env_rates, raw_rates = [], []
        for _ in range(args.repeats):
            env_rates.append(time_env(env, actions))
            raw_rates.append(time_raw(env, actions))
        best_env, best_raw = max(env_rates), max(raw_rates)
        u = env.unwrapped
        results[task] = {
            "steps_per_s": round(best_env, 1),
            "raw_steps_per_s": round(best_raw, 1),
            "ratio": round(best_env / best_raw, 3),
        }
        print(
            f"{task:22s} env {best_env:8.1f} steps/s   raw mj_step {best_raw:8.1f} steps/s   ratio "
            f"{best_env / best_raw:.3f}   (physics dt {u.model.opt.timestep} s, {u.frame_skip} substeps/step)"
        )
    print(json.dumps(results))


if __name__ == "__main__":
    main()
