"""Evaluation success of a trained agent, with and without proposals replayed from its best training episodes.

    python benchmarks/evaluation_replays.py CHECKPOINT [--episodes 20] [--variants paper replays-10]

CHECKPOINT is an agent file (a run's ``checkpoint/agent.pt``). It prints which training episodes in the
agent's replay buffer reached the target, then, for each variant, the success rate and return over the
same seeded evaluation episodes (``ai_agent.episodes.evaluation_seeds`` from the checkpoint's episode);
each variant starts from a fresh load of the checkpoint, so the order of the variants does not matter.
Variants change planner settings at evaluation time only (training is not touched):

- ``paper``: as trained (no replays: the original's evaluation);
- ``replays-K``: ``planner.replay_episodes=K`` (the K highest-return training episodes propose their
  executed actions from their state nearest to the current one, ``replay_samples`` copies each);
- ``candidates-xF``: F times the planner's candidates and no replays (more search, the same proposals).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch

import tilted_envs  # noqa: F401  (registers the tasks)
from ai_agent import Agent
from ai_agent.config import apply_overrides
from ai_agent.episodes import evaluation_seeds, run_episode


def overrides(variant: str, agent: Agent) -> list[str]:
    if variant == "paper":
        return ["planner.replay_episodes=0"]
    if variant.startswith("replays-"):
        return [f"planner.replay_episodes={int(variant.split('-', 1)[1])}"]
    if variant.startswith("candidates-x"):
        factor = int(variant.split("-x", 1)[1])
        return ["planner.replay_episodes=0", f"planner.candidates={agent.config.planner.candidates * factor}"]
    raise ValueError(f"unknown variant {variant!r}; allowed: paper, replays-K, candidates-xF")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("--env", default="TiltedPushing-v0")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--variants", nargs="+", default=["paper", "replays-10"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    agent = Agent.load(args.checkpoint)
    episodes = agent.buffer.episodes
    successes = [k for k, ep in enumerate(episodes) if float(ep.rewards.max()) >= 1.0]
    print(f"checkpoint: {args.checkpoint} (after {agent.episodes_seen} training episodes, seed {agent.config.seed})")
    print(f"training episodes that reached the target: {len(successes)} {successes}")
    starts = [float(episodes[k].observations[0, 0]) for k in successes]
    print(f"their start ball x (normalized, the table's half-width = 1): {np.round(starts, 2).tolist()}")
    seeds = evaluation_seeds(agent.config.seed, agent.episodes_seen, args.episodes)
    print(f"evaluation reset seeds: {seeds[0]} + k * 10^7, k < {args.episodes}")
    print()
    print(
        "| variant | evaluation success | return (mean ± std) | steps in the zone per episode "
        "| success from x < 0 / x >= 0 | s / episode |"
    )
    print("|---|---|---|---|---|---|")
    env = gym.make(args.env)
    for variant in args.variants:
        agent = Agent.load(args.checkpoint)
        apply_overrides(agent.config, overrides(variant, agent))
        returns, wins, in_zone, start = [], 0, [], time.perf_counter()
        by_side = {True: [0, 0], False: [0, 0]}  # start ball x < 0: [successes, episodes]
        for seed in seeds:
            left = float(env.reset(seed=seed)[0][0]) < 0.0
            ret, success, _, _ = run_episode(env, agent, seed, evaluation=True)
            returns.append(ret)
            wins += int(success)
            by_side[left][0] += int(success)
            by_side[left][1] += 1
            in_zone.append(int(ret))  # each step in the zone pays 1, everything else < 0.001 per step
        took = (time.perf_counter() - start) / len(seeds)
        r, rate = np.array(returns), 100 * wins / len(seeds)
        sides = " / ".join(f"{by_side[side][0]}/{by_side[side][1]}" for side in (True, False))
        print(
            f"| {variant} | {wins}/{len(seeds)} ({rate:.0f} %) | {r.mean():.3f} ± {r.std(ddof=1):.3f} "
            f"| {np.mean(in_zone):.1f} | {sides} | {took:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
