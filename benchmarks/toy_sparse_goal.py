"""How far the agent pushes into an unrewarded, costly corridor: the sparse-goal toy of the test suite.

    python benchmarks/toy_sparse_goal.py [--episodes 10] [--seeds 0 1 2]

The toy (``tests/ai_agent/toy_env.py::SparseGoalEnv``): a point starts at the wall x = 0 of [0, 1], pays
0.1 a^2 per step and earns 1 per step beyond x = 0.5. For three agents with the test suite's small planner
(``tests/ai_agent/test_agent.py::SMALL``) — ``ai`` with the raw reward scale and w = 10^6 (the paper's),
``ai`` with ``objective.reward_scale=normalized`` and w = 10, and the non-intrinsic agent — it prints, per
seed, the farthest x of every episode and the first episode that reached the goal.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402

from ai_agent import Agent  # noqa: E402
from tests.ai_agent.test_agent import small_config  # noqa: E402
from tests.ai_agent.toy_env import SPARSE_ENV_ID, SparseGoalEnv  # noqa: E402

AGENTS = {
    "ai, raw, w 1e6": (True, "raw", 1e6, "seen"),
    "ai, normalized, w 10": (True, "normalized", 10.0, "seen"),
    "ai, normalized, w 10, clip to the space": (True, "normalized", 10.0, "space"),
    "non-intrinsic": (False, "raw", 1e6, "seen"),
    "non-intrinsic, clip to the space": (False, "raw", 1e6, "space"),
}


def farthest(intrinsic: bool, scale: str, weight: float, bounds: str, seed: int, episodes: int) -> list[float]:
    config = small_config(intrinsic=intrinsic, seed=seed)
    config.objective.reward_scale, config.objective.reward_weight = scale, weight  # type: ignore[attr-defined]
    config.model.imagined_state_bounds = bounds  # type: ignore[attr-defined]
    env = gym.make(SPARSE_ENV_ID)
    agent = Agent(env.observation_space, env.action_space, config)
    out = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        best, done = float(obs[0]), False
        while not done:
            action = agent.act(obs)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            agent.observe(obs, action, float(reward), next_obs)
            obs, done = next_obs, terminated or truncated
            best = max(best, float(obs[0]))
        agent.end_episode()
        out.append(best)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--agents", nargs="+", choices=list(AGENTS), help="a subset of the agents (default: all)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"| agent | seed | farthest x per episode (goal {SparseGoalEnv.goal}) | first episode at the goal |")
    print("|---|---|---|---|")
    only = [a for a in AGENTS if args.agents is None or a in args.agents]
    for label in only:
        intrinsic, scale, weight, bounds = AGENTS[label]
        for seed in args.seeds:
            xs = farthest(intrinsic, scale, weight, bounds, seed, args.episodes)
            first = next((k + 1 for k, x in enumerate(xs) if x >= SparseGoalEnv.goal), None)
            shown = " ".join(f"{x:.2f}" for x in xs)
            print(f"| {label} | {seed} | {shown} | {first or f'never in {args.episodes}'} |", flush=True)


if __name__ == "__main__":
    main()
