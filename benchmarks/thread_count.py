"""Planning time per step of a published agent on 1 thread and on more, alternating.

    .venv/bin/python benchmarks/thread_count.py [--agent results/long/TiltedPushing-v0/ai/seed2/final/agent.pt]
        [--threads 1 2] [--steps 3] [--repeats 2]

Run it beside whatever the machine is doing (a bench, a training run): the point is how torch's threads
fare when the cores are not idle. Each repeat times ``--steps`` calls of ``act(obs, evaluation=True)`` on
the first observation of a reset (seed 1), after one untimed call, for each thread count in turn.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import torch

import tilted_envs  # noqa: F401
from ai_agent import Agent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agent", default="results/long/TiltedPushing-v0/ai/seed2/final/agent.pt")
    parser.add_argument("--env", default="TiltedPushing-v0")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    if min(args.threads) < 1 or args.steps < 1 or args.repeats < 1:
        parser.error(f"--threads, --steps and --repeats must be >= 1, got {args.threads}, {args.steps}, {args.repeats}")
    agent = Agent.load(args.agent)
    obs, _ = gym.make(args.env).reset(seed=1)
    for repeat in range(args.repeats):
        for threads in args.threads:
            torch.set_num_threads(threads)
            agent.act(obs, evaluation=True)
            started = time.perf_counter()
            for _ in range(args.steps):
                agent.act(obs, evaluation=True)
            seconds = (time.perf_counter() - started) / args.steps
            print(f"repeat {repeat + 1}: {threads} thread(s): {seconds:.3f} s per act()", flush=True)


if __name__ == "__main__":
    main()
