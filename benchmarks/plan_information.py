"""Which plans an MPC agent's information term pays for, from where, under which model noise.

    python benchmarks/plan_information.py CHECKPOINT [--env TiltedPushing-v1] [--std 0.001 --std 0.03 ...]
                                          [--dims all --dims ball] [--estimator mutual_information]

From three kinds of start on the table (x = -0.1, 0, 0.1 m each) the agent's objective scores three plan
families for the planning horizon, with its model as it is but for the predictive std (``--std``, the
``model.fixed_std`` the information term assumes) and the dimensions it scores (``--dims``: ``all`` or
``ball``, the ball's position and velocity, ``objective.information_dimensions=[0, 1, 2, 3]``):

- starts: the *start row* (ball at y = -0.15 m on the finger, where every episode begins), *y = +0.10*
  (ball on the finger near the target's height, where the run's ball has rarely or never been) and *out of
  reach* (ball at rest at the bottom wall, y = -0.245 m, below the finger: nothing the agent does can move it);
- plans: *hold* (action 0), *push* (full speed up the table, which on TiltedPushing-v1 carries a centred ball
  to the top) and *white* (100 plans of N(0, 1) actions, clipped: jitter).

Each cell is the median over the three x starts of the information gain (nats; for *white*, each start's
median over its 100 plans). Three ratios follow: *dropped / held* (out of reach hold over start row hold),
*+0.10 / start row* (both held) and *white / push* (both from the start row). An information term that points
at ignorance scores *y = +0.10* above the start row and *out of reach* far below it (a dropped ball teaches
nothing), and should not pay more for jitter than for carrying the ball. The samples come from a generator
seeded 0, so the same command prints the same table; other samples move single cells by up to about 20 %.

The last line is one JSON object: {"<std> <dims>": {"<start> <plan>": nats}}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import gymnasium as gym
import numpy as np
import torch

import tilted_envs  # noqa: F401  (registers the tasks)
from ai_agent import Agent
from ai_agent.objectives.free_energy import NESTED_ESTIMATORS, ExpectedFreeEnergy
from baselines.information_map import FINGER_OFFSET

STARTS_X = (-0.1, 0.0, 0.1)
"""Ball x starts (m)."""
STARTS = {"start row": -0.15, "y=+0.10": 0.10, "out of reach": -0.24}
"""Ball y starts (m); the out-of-reach ball is dropped and settles at the bottom wall."""
BALL_DIMENSIONS = (0, 1, 2, 3)
"""The ball's position and velocity columns of the tilted tasks' observation."""


def start_observation(env: gym.Env, x: float, y: float) -> np.ndarray:
    """The observation with the ball at (x, y) on the finger, or, below the finger's reach, at rest there."""
    if y > -0.2:
        options = {"ball_position": (x, y), "finger_position": (x, y - FINGER_OFFSET)}
        return env.reset(seed=1, options=options)[0]
    obs, _ = env.reset(seed=1, options={"ball_position": (x, y), "finger_position": (x, -0.12)})
    for _ in range(4):  # the ball settles against the bottom wall
        obs = env.step(np.zeros(env.action_space.shape, dtype=np.float32))[0]
    return obs


def plan_families(horizon: int, action_size: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """The scored plans, ``[N, H, A]`` in [-1, 1] each."""
    hold = torch.zeros(1, horizon, action_size)
    push = hold.clone()
    push[..., 1] = 1.0
    white = torch.randn(100, horizon, action_size, generator=generator).clamp(-1, 1)
    return {"hold": hold, "push": push, "white": white}


@torch.no_grad()
def score(agent: Agent, env: gym.Env, std: float, dims: str, estimator: str) -> dict[str, float]:
    """The table's cells for one (std, dims) setting."""
    agent.dynamics.set_fixed_std(std)
    settings = dataclasses.replace(
        agent.config.objective,
        information_dimensions=None if dims == "all" else BALL_DIMENSIONS,
        estimator=estimator,
        propagation="members" if estimator in NESTED_ESTIMATORS else "sample",
    )
    objective = ExpectedFreeEnergy(agent.dynamics, settings, agent.objective.action_low, agent.objective.action_high)
    generator = torch.Generator().manual_seed(0)
    plans = plan_families(agent.config.planner.horizon, agent.action_size, generator)
    out: dict[str, float] = {}
    for start, y in STARTS.items():
        values: dict[str, list[float]] = {name: [] for name in plans}
        for x in STARTS_X:
            raw = torch.as_tensor(start_observation(env, x, y), dtype=torch.float32)
            state = agent.dynamics.normalize_obs(raw)
            for name, plan in plans.items():
                objective.start_episode()
                _, parts = objective(state, plan, generator=generator)
                values[name].append(float(parts["information_gain"].median()))
        out.update({f"{start} {name}": float(np.median(v)) for name, v in values.items()})
    return out


def ratio_columns(cells: dict[str, float]) -> dict[str, float]:
    """The three comparisons the table is read by, as ratios of its cells."""
    held = cells["start row hold"]
    return {
        "dropped / held": cells["out of reach hold"] / held,
        "+0.10 / start row": cells["y=+0.10 hold"] / held,
        "white / push": cells["start row white"] / cells["start row push"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="an agent.pt (a bench run's checkpoint/agent.pt or final/agent.pt)")
    parser.add_argument("--env", default="TiltedPushing-v1")
    parser.add_argument("--std", type=float, action="append", help="fixed std(s) to score with (default 0.001, 0.03)")
    parser.add_argument("--dims", action="append", choices=("all", "ball"), help="default: all, then ball")
    parser.add_argument("--estimator", default="mutual_information")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    for std in args.std or []:
        if not std > 0:
            parser.error(f"--std must be > 0, got {std}")
    agent = Agent.load(args.checkpoint)
    if agent.config.model.fixed_std is None:
        parser.error(f"{args.checkpoint}'s model learns its std: --std applies to a fixed-std model only")
    env = gym.make(args.env)
    results: dict[str, dict[str, float]] = {}
    header = None
    for std in args.std or [0.001, 0.03]:
        for dims in args.dims or ["all", "ball"]:
            cells = score(agent, env, std, dims, args.estimator)
            ratios = ratio_columns(cells)
            if header is None:
                header = " | ".join(f"{k:>18s}" for k in (*cells, *ratios))
                print(f"{'std':>6s} {'dims':>4s} | {header}")
            values = [f"{v:18.0f}" for v in cells.values()] + [f"{v:18.2f}" for v in ratios.values()]
            print(f"{std:6.3f} {dims:>4s} | " + " | ".join(values))
            results[f"{std} {dims}"] = cells | ratios
    print(json.dumps(results))


if __name__ == "__main__":
    main()
