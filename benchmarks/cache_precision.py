"""How much the 8-bit plan cache (``planner.cache_dtype=uint8``) changes what the agent plans.

    python benchmarks/cache_precision.py CHECKPOINT [--states 100]

From a trained agent (a run's ``checkpoint/agent.pt``), at ``--states`` training states drawn from its
replay buffer, it plans one step in training mode (the information term on) with the cache as trained
(float32) and with the same cache rounded to 8 bits, from the same planning generator seed, and prints the
distance between the two first actions. As the scale to read it against, it prints the distance between
two float32 plans from different generator seeds: the planner's own sampling noise.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from ai_agent import Agent
from ai_agent.checkpoint import _box
from ai_agent.config import AgentConfig
from ai_agent.files import load_checkpoint


def load(path: str, cache_dtype: str) -> Agent:
    state = load_checkpoint(path, "an agent")
    config = AgentConfig.from_dict(state["config"])
    config.planner.cache_dtype = cache_dtype  # type: ignore[assignment]
    agent = Agent(_box(state["observation_space"]), _box(state["action_space"]), config)
    agent.load_state_dict(state)
    return agent


def first_action(agent: Agent, observation: np.ndarray, seed: int) -> np.ndarray:
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        raw = torch.as_tensor(observation, dtype=torch.float32)
        state = agent.dynamics.normalize_obs(raw)

        def objective(candidates: torch.Tensor) -> torch.Tensor:
            return agent.objective(state, candidates, generator=generator)[0]

        agent.planner.reset()
        plan, _ = agent.planner.plan(objective, state, generator, remember=False, cache_key=raw)
    return plan[0].numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint")
    parser.add_argument("--states", type=int, default=100)
    args = parser.parse_args()
    torch.set_num_threads(1)
    exact, rounded = load(args.checkpoint, "float32"), load(args.checkpoint, "uint8")
    observations = np.concatenate([e.observations[:-1] for e in exact.buffer.episodes])
    picks = np.random.default_rng(0).choice(len(observations), size=args.states, replace=False)
    quantized, noise = [], []
    for k, index in enumerate(picks):
        a = first_action(exact, observations[index], seed=k)
        quantized.append(np.abs(a - first_action(rounded, observations[index], seed=k)).max())
        noise.append(np.abs(a - first_action(exact, observations[index], seed=10_000 + k)).max())
    for label, values in (("float32 vs uint8 cache, same seed", quantized), ("float32, two seeds", noise)):
        v = np.array(values)
        print(
            f"| {label} | median {np.median(v):.4f} | mean {v.mean():.4f} | max {v.max():.4f} "
            f"| identical (< 1e-6) {np.mean(v < 1e-6):.0%} |"
        )
    print(f"(max over action dimensions of |a - a'| in [-1, 1] units, at {args.states} states of {args.checkpoint})")


if __name__ == "__main__":
    main()
