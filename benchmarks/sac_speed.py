"""SAC's training speed in the bench against plain stable-baselines3, measured side by side.

    python benchmarks/sac_speed.py [--steps 2400] [--repeats 2] [--preset long] [--threads 1]

Three ways to train SAC on TiltedPushing-v0 for the same ``--steps`` env steps with the bench preset's SAC
settings (``--preset``'s ``sac`` section) and the same seed, one after the other, ``--repeats`` times
alternating (the machine is shared: only ratios measured in one run mean something):

- ``plain``: ``SAC("MlpPolicy", env, **settings).learn(steps)``, SB3 alone, its env wrapped only in
  ``Monitor`` and the bench's per-episode reset seeds (so that the two see the same episodes);
- ``learner``: the bench's ``SACLearner``, ``train_episode`` until the steps are done (its one ``learn``
  call, paused at every episode's end);
- ``run``: the learner as the bench runs it (``ai_agent.loop.run_loop``: metrics, and a checkpoint with the
  replay buffer every ``checkpoint_every`` episodes of the preset), without evaluations, over the whole
  episodes that hold ``--steps``.

It prints env steps per second of each, the ratio to ``plain`` of the same repeat, and whether the
learner's network parameters at the end equal plain SB3's bit for bit. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import tilted_envs  # noqa: F401
from ai_agent.loop import run_loop
from baselines.agents.sac import SACLearner, SeededResets, sac_settings
from baselines.config import SACConfig, make_bench_config

TASK = "TiltedPushing-v0"


def plain(config: SACConfig, steps: int, seed: int) -> tuple[float, list[torch.Tensor]]:
    env = DummyVecEnv([lambda: SeededResets(Monitor(gym.make(TASK), info_keywords=("is_success",)), seed)])
    model = SAC("MlpPolicy", env, **sac_settings(config, steps), seed=seed, device="cpu")
    model.set_logger(configure(None, []))
    started = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - started
    env.close()
    return wall, [p.detach().clone() for p in model.policy.parameters()]


def learner(config: SACConfig, steps: int, seed: int) -> tuple[float, list[torch.Tensor]]:
    sac = SACLearner(TASK, config, seed, total_steps=steps)
    started = time.perf_counter()
    done, episode = 0, 0
    while done < steps:
        done += sac.train_episode(seed + episode).steps
        episode += 1
    wall = time.perf_counter() - started
    params = [p.detach().clone() for p in sac.model.policy.parameters()]
    sac.close()
    return wall, params


def run(config: SACConfig, steps: int, seed: int, checkpoint_every: int) -> float:
    """Seconds per env step of run_loop over ceil(steps / episode length) episodes."""
    episode_steps = gym.spec(TASK).max_episode_steps or 1
    episodes = -(-steps // episode_steps)
    # One episode more in the budget and a pause before it: no final evaluation (nor any other: eval_every
    # past the end), whose cost is the policy's and the same for any trainer.
    sac = SACLearner(TASK, config, seed, total_steps=(episodes + 1) * episode_steps)
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        run_loop(
            sac, Path(folder), episodes + 1, seed, eval_every=episodes + 2, checkpoint_every=checkpoint_every,
            stop=episodes,
        )  # fmt: skip
        wall = time.perf_counter() - started
    sac.close()
    return wall / (episodes * episode_steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2_400, help="env steps per measurement (default 2400)")
    parser.add_argument("--repeats", type=int, default=2, help="alternating repeats (default 2)")
    parser.add_argument("--preset", default="long", help="the bench preset whose SAC settings are used")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.steps < 1 or args.repeats < 1 or args.threads < 1:
        parser.error(f"--steps, --repeats and --threads must be >= 1, got {args.steps}, {args.repeats}, {args.threads}")
    torch.set_num_threads(args.threads)
    bench = make_bench_config(args.preset)
    config = bench.sac
    print(f"{TASK}, {args.steps} env steps, {args.preset} preset's SAC settings, {args.threads} thread(s)")
    results: dict[str, Any] = {"steps": args.steps, "preset": args.preset, "repeats": []}
    for repeat in range(args.repeats):
        plain_s, plain_params = plain(config, args.steps, args.seed)
        learner_s, learner_params = learner(config, args.steps, args.seed)
        run_s = run(config, args.steps, args.seed, bench.checkpoint_every) * args.steps
        same = all(torch.equal(a, b) for a, b in zip(plain_params, learner_params, strict=True))
        row = {
            "plain_steps_per_s": args.steps / plain_s,
            "learner_steps_per_s": args.steps / learner_s,
            "run_steps_per_s": args.steps / run_s,
            "learner_ratio": plain_s / learner_s,
            "run_ratio": plain_s / run_s,
            "same_parameters": same,
        }
        results["repeats"].append(row)
        print(
            f"repeat {repeat + 1}: plain {row['plain_steps_per_s']:.1f} steps/s, learner "
            f"{row['learner_steps_per_s']:.1f} ({row['learner_ratio']:.2f}x), run {row['run_steps_per_s']:.1f} "
            f"({row['run_ratio']:.2f}x), learner's parameters equal plain SB3's: {same}"
        )
    print(json.dumps(results))


if __name__ == "__main__":
    main()
