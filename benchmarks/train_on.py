"""Train an agent file on, episode by episode, as the bench would have (reset seed = seed + episode).

    python benchmarks/train_on.py AGENT_FILE OUT_FOLDER EPISODES [--env TiltedPushing-v0]

Loads ``AGENT_FILE`` (``Agent.save``'s format), trains until it has seen ``EPISODES`` episodes and writes
``OUT_FOLDER/train.jsonl`` (one line per episode: return, success, seconds) and ``agent_NNNN.pt`` every 10
episodes and after every successful one. Used to bring the ``ai`` agent's first-success run on to the
checkpoints that ``benchmarks/evaluation_replays.py`` measures (docs/agent.md, "Evaluations").
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import torch

import tilted_envs  # noqa: F401  (registers the tasks)
from ai_agent import Agent
from ai_agent.episodes import run_episode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("agent")
    parser.add_argument("out", type=Path)
    parser.add_argument("episodes", type=int)
    parser.add_argument("--env", default="TiltedPushing-v0")
    args = parser.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    agent = Agent.load(args.agent)
    env = gym.make(args.env)
    with (args.out / "train.jsonl").open("a") as log:
        while agent.episodes_seen < args.episodes:
            episode, start = agent.episodes_seen, time.perf_counter()
            ret, success, _, _ = run_episode(env, agent, agent.config.seed + episode)
            line = {"episode": episode, "return": ret, "success": success, "s": time.perf_counter() - start}
            log.write(json.dumps(line) + "\n")
            log.flush()
            if agent.episodes_seen % 10 == 0 or success:
                agent.save(args.out / f"agent_{agent.episodes_seen:04d}.pt")


if __name__ == "__main__":
    main()
