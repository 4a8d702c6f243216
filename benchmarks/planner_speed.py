"""Planning and model-fitting speed of the agent's presets, and planning quality against ``paper``.

    python benchmarks/planner_speed.py [--threads 2] [--states 4] [--presets paper fast]

Setup (the original's shapes): TiltedPushing-v0 with rotation off (8-D observation, 2-D action), so
the dynamics MLP is 10 -> 64 -> 64 -> 8 and the reward MLP 10 -> 32 -> 1, 5 members. The model is
fitted on 12 random-action episodes (the same trained model for every preset), then from the first
``--states`` states of a held-out episode each preset plans (mutual information with the full E x E
likelihoods; the paper preset with its 500 cached-plan proposals in iteration 0, the cache filled by
one planned episode first). For each preset it reports:

- ``plan_hz``: planning steps per second;
- ``fit_s_per_episode``: one episode's model fitting with that preset's training settings on a
  buffer of 32 episodes (paper: 600 gradient steps of 32 windows, L = 20);
- ``episode_s``: 30 planning steps + one fitting;
- ``quality``: the objective value its plans reach, divided by the paper preset's, both evaluated
  with the paper objective on the same model, states and imagination noise (>= 0.98 means no loss).

The last line is one JSON object: {"<preset>": {"plan_hz": ..., "fit_s_per_episode": ..., "episode_s": ...,
"quality": ...}, ...}.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
import torch

import tilted_envs  # noqa: F401
from ai_agent import Agent, make_config
from ai_agent.training import Episode


def collect(env: gym.Env, episodes: int, seed: int) -> list[Episode]:
    out = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        env.action_space.seed(seed + k)
        observations, actions, rewards = [obs], [], []
        done = False
        while not done:
            a = env.action_space.sample()
            obs, r, terminated, truncated, _ = env.step(a)
            observations.append(obs)
            actions.append(a)
            rewards.append(r)
            done = terminated or truncated
        out.append(Episode(np.stack(observations), np.stack(actions), np.array(rewards, dtype=np.float32)))
    return out


OVERRIDES: list[str] = []


def build(preset: str, env: gym.Env, episodes: list[Episode], trained: Agent | None) -> Agent:
    agent = Agent(env.observation_space, env.action_space, make_config(preset, [] if preset == "paper" else OVERRIDES))
    for e in episodes:
        agent.buffer.add(e)
        agent.dynamics.update_normalizers(e.observations, e.actions, e.rewards)
    agent.episodes_seen = len(episodes)
    if trained is not None:
        agent.dynamics.load_state_dict(trained.dynamics.state_dict())
    return agent


def plan_value(reference: Agent, state: torch.Tensor, plan: torch.Tensor, seeds: int = 8) -> float:
    """The paper objective of one plan, averaged over imagination noise (common random numbers)."""
    values = []
    for s in range(seeds):
        g = torch.Generator().manual_seed(10_000 + s)
        values.append(float(reference.objective(state, plan.unsqueeze(0), generator=g)[0][0]))
    return float(np.mean(values))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--states", type=int, default=8)
    parser.add_argument("--presets", nargs="+", default=["paper", "fast"])
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="overrides applied to every preset except paper (for tuning)",
    )
    args = parser.parse_args()
    OVERRIDES.extend(args.overrides)
    torch.set_num_threads(args.threads)
    env = gym.make("TiltedPushing-v0", finger_rotation=False)
    data = collect(env, 12, seed=0)
    held_out = collect(env, 1, seed=100)[0]

    # One trained model for every preset: fitted with the paper settings.
    trained = build("paper", env, data, None)
    trained.trainer.fit(trained.buffer, trained.rng, trained.generator)
    fit_buffer = collect(env, 32, seed=200)

    results: dict[str, dict[str, float]] = {}
    plans: dict[str, list[torch.Tensor]] = {}
    states = [trained.dynamics.normalize_obs(torch.as_tensor(o)) for o in held_out.observations[: args.states]]
    for preset in args.presets:
        agent = build(preset, env, data, trained)
        # Fill the plan cache with one planned episode, as after the first planned episode of a run.
        obs, _ = env.reset(seed=300)
        for _ in range(30):
            obs, *_ = env.step(agent.act(obs))
        agent.planner.reset()
        times, preset_plans = [], []
        for state in states:
            start = time.perf_counter()

            def objective(c: torch.Tensor, agent: Agent = agent, state: torch.Tensor = state) -> torch.Tensor:
                return agent.objective(state, c, generator=agent.generator)[0]

            plan, _ = agent.planner.plan(objective, state, agent.generator, remember=False)
            times.append(time.perf_counter() - start)
            preset_plans.append(plan)
            agent.planner.reset()
        plans[preset] = preset_plans
        fitter = build(preset, env, fit_buffer, trained)
        start = time.perf_counter()
        fitter.trainer.fit(fitter.buffer, fitter.rng, fitter.generator)
        fit_s = time.perf_counter() - start
        plan_s = float(np.mean(times))
        results[preset] = {
            "plan_hz": round(1.0 / plan_s, 3),
            "fit_s_per_episode": round(fit_s, 3),
            "episode_s": round(30 * plan_s + fit_s, 3),
        }
        print(
            f"{preset:8s} planning {1 / plan_s:6.2f} Hz ({plan_s * 1000:.0f} ms/step)   fitting {fit_s:6.2f} s/episode"
            f"   episode {30 * plan_s + fit_s:6.2f} s",
            flush=True,
        )
    if "paper" in plans:
        reference = build("paper", env, data, trained)
        paper_values = [plan_value(reference, s, p) for s, p in zip(states, plans["paper"], strict=True)]
        for preset in args.presets:
            values = [plan_value(reference, s, p) for s, p in zip(states, plans[preset], strict=True)]
            results[preset]["quality"] = round(float(np.sum(values) / np.sum(paper_values)), 4)
            print(f"{preset:8s} planning quality vs paper: {results[preset]['quality']:.4f}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
