"""How long an MPC agent's model keeps the ball where it really is, under scripted plans from the start row.

    python benchmarks/imagination_check.py CHECKPOINT [--fit SPEC ...] [--steps 3000] [--holdout 10]
                                           [--env TiltedPushing-v0] [--threads 1]

``CHECKPOINT`` is an agent.pt (a bench run's ``checkpoint/agent.pt``; a published ``final/agent.pt`` has no
buffer, so no composition and no ``--fit``). From five ball
starts of the start row (x = -0.1 ... 0.1 m, y = -0.15 m, the finger 3 cm below, at rest) three constant
plans run for the planning horizon, in the env and in each member's open-loop imagination (its own mean
prediction, clipped like the imagined states): *hold* (action 0: the ball rests on the finger and stays),
*push* (full speed up the table: the ball rides the finger to the top) and *push/2* (half speed). The
table gives the median over starts and members of the distance between the imagined and the real ball
after 1, 3, 5 and 10 steps (m), and the ball's y after the horizon, imagined (median member) / real.

It also gives the buffer's composition: the fraction of its steps with the ball below the finger's reach
(y < -0.20 m), on the finger's face (|dx| < 2 cm, 1.5 cm < dy < 3.5 cm of the fingertip), at rest there
(|a_y| < 0.25), and pushed up there (a_y > 0.5); of the steps with the ball on the face, the fraction
whose next step still has it there, and the longest such stretch of an episode (median and maximum).

``--fit SPEC`` fits a fresh model (the checkpoint's settings otherwise) on the buffer less its last
``--holdout`` episodes for ``--steps`` gradient steps, and checks it the same way. SPEC is a comma-separated
list of ``hidden=64-64`` (the transition MLP's widths), ``levels=5`` (the multi-step loss), ``batch=16``
(windows per step), ``std=fixed|learned``, ``relative=on|off`` (the ball's position relative to the
fingertip as an extra input: ``model.input_differences``), ``data=all|in-reach`` (``in-reach``: each episode cut at the
first step that leaves the ball below the finger's reach) and ``scripted=N`` (N episodes added to the fitting
data: a third each of hold, push and push/2 with N(0, 0.1) action noise, from the env's own resets,
seeds 1000 ...); e.g. ``--fit hidden=64-64 --fit hidden=200-200-200 --fit data=in-reach``.

The last line is one JSON object: {"buffer": {...}, "models": {"<name>": {"<plan>": [errors at 1/3/5/10]}}}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import tilted_envs  # noqa: F401  (registers the tasks)
from ai_agent import Agent
from ai_agent.training import Episode, ModelFitter, ReplayBuffer
from baselines.information_map import FINGER_OFFSET

STARTS_X = (-0.1, -0.05, 0.0, 0.05, 0.1)
"""Ball x starts (m) in the start row."""
START_Y = -0.15
"""The start row's ball y (m); the finger starts ``FINGER_OFFSET`` below the ball, as at a reset."""
PLANS = {"hold": 0.0, "push": 1.0, "push/2": 0.5}
"""Constant plans: the action's y component (the rest 0)."""
REACH_Y = -0.20
"""m: below this ball y the finger cannot reach the ball any more."""
STEPS = (1, 3, 5, 10)
"""Steps after which the imagined ball is compared with the real one."""


def finger_columns(obs_size: int) -> tuple[int, int]:
    """The fingertip's x and y columns of the observation (10-D with the finger's yaw, 8-D without)."""
    return (6, 7) if obs_size == 10 else (4, 5)


def relative_ball(env: gym.Env, obs_size: int) -> tuple[tuple[float, ...], ...]:
    """``model.input_differences`` that give the model the ball's position relative to the fingertip."""
    hx, hy = env.unwrapped.layout.accessible_half_extents
    lx, ly = env.unwrapped.finger_limits
    fx_col, fy_col = finger_columns(obs_size)
    return ((0, fx_col, lx / hx), (1, fy_col, ly / hy))


def buffer_composition(agent: Agent, env: gym.Env) -> dict[str, float]:
    """Where the ball was in the buffer's steps, relative to the finger's reach and face."""
    hx, hy = env.unwrapped.layout.accessible_half_extents
    lx, ly = env.unwrapped.finger_limits
    fx_col, fy_col = finger_columns(agent.obs_size)
    obs = np.concatenate([e.observations[:-1] for e in agent.buffer.episodes])
    act = np.concatenate([e.actions for e in agent.buffer.episodes])
    ball_y = obs[:, 1] * hy
    # Per episode: does the ball stay on the face from one step to the next, and for how long at most.
    faces, stays, longest = [], [], []
    for e in agent.buffer.episodes:
        face = _on_face(e.observations, hx, hy, lx, ly, fx_col, fy_col)
        faces.append(face[:-1])
        stays.append(face[1:][face[:-1]])
        run = best = 0
        for f in face:
            run = run + 1 if f else 0
            best = max(best, run)
        longest.append(best)
    on_face = np.concatenate(faces)
    return {
        "steps": float(len(obs)),
        "out_of_reach": float(np.mean(ball_y < REACH_Y)),
        "on_finger": float(np.mean(on_face)),
        "at_rest_on_finger": float(np.mean(on_face & (np.abs(act[:, 1]) < 0.25))),
        "pushed_up_on_finger": float(np.mean(on_face & (act[:, 1] > 0.5))),
        "stays_on_finger": float(np.mean(np.concatenate(stays))),
        "longest_on_finger_median": float(np.median(longest)),
        "longest_on_finger_max": float(np.max(longest)),
    }


def _on_face(obs: np.ndarray, hx: float, hy: float, lx: float, ly: float, fx_col: int, fy_col: int) -> np.ndarray:
    """Which observations (rows) have the ball on the finger's face."""
    dx, dy = obs[:, 0] * hx - obs[:, fx_col] * lx, obs[:, 1] * hy - obs[:, fy_col] * ly
    return np.asarray((np.abs(dx) < 0.02) & (dy > 0.015) & (dy < 0.035))


@torch.no_grad()
def imagination_errors(agent: Agent, env: gym.Env) -> dict[str, list[float]]:
    """Per plan, the median over starts and members of |imagined - real ball| (m) after each of ``STEPS``, and
    (``"<plan> end y"``) the medians of the members' imagined and of the real ball y after the horizon."""
    horizon = agent.config.planner.horizon
    hx, hy = env.unwrapped.layout.accessible_half_extents
    scale = np.array([hx, hy])
    out: dict[str, list[float]] = {}
    for name, push in PLANS.items():
        action = np.zeros(agent.action_size, dtype=np.float32)
        action[1] = push
        plan = np.tile(action, (horizon, 1))
        errors, ends = [], []
        for x in STARTS_X:
            options = {"ball_position": (x, START_Y), "finger_position": (x, START_Y - FINGER_OFFSET)}
            obs, _ = env.reset(seed=1, options=options)
            real = np.array([env.step(action)[4]["ball_position"][:2] for _ in range(horizon)])  # [H, 2]
            imagined = agent.imagine_plan(obs, plan)[:, 1:, :2].transpose(1, 0, 2) * scale  # [H, E, 2]
            errors.append(np.linalg.norm(imagined - real[:, None], axis=-1))  # [H, E]
            ends.append((float(np.median(imagined[-1, :, 1])), float(real[-1, 1])))
        stacked = np.stack(errors)  # [starts, H, E]
        out[name] = [float(np.median(stacked[:, k - 1])) for k in STEPS if k <= horizon]
        out[f"{name} end y"] = [float(np.median([e[0] for e in ends])), float(np.median([e[1] for e in ends]))]
    return out


def cut_at_reach(episode: Episode, env: gym.Env) -> Episode:
    """``episode`` up to (and including) its first step that leaves the ball below the finger's reach."""
    y = episode.observations[:, 1] * env.unwrapped.layout.accessible_half_extents[1]
    out = np.nonzero(y < REACH_Y)[0]
    k = len(episode.actions) if len(out) == 0 else min(len(episode.actions), max(int(out[0]), 1))
    return Episode(episode.observations[: k + 1], episode.actions[:k], episode.rewards[:k])


def scripted_episodes(env: gym.Env, count: int, action_size: int) -> list[Episode]:
    """``count`` episodes of the constant plans (hold, push, push/2 in turn) with N(0, 0.1) action noise."""
    rng = np.random.default_rng(123)
    pushes = list(PLANS.values())
    out = []
    for k in range(count):
        obs, _ = env.reset(seed=1000 + k)
        observations, actions, rewards = [obs], [], []
        for _ in range(env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 30):
            action = rng.normal(0.0, 0.1, action_size).astype(np.float32)
            action[1] += pushes[k % len(pushes)]
            action = np.clip(action, -1.0, 1.0)
            obs, reward, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
            if terminated or truncated:
                break
        out.append(Episode(np.array(observations), np.array(actions), np.array(rewards, dtype=np.float64)))
    return out


def fresh_fit(base: Agent, spec: str, steps: int, holdout: int, env: gym.Env) -> tuple[Agent, float, float]:
    """A new model with ``spec``'s settings fitted on the buffer less its last ``holdout`` episodes; returns it,
    its fitting seconds and mean loss."""
    settings = dict(item.split("=", 1) for item in spec.split(","))
    unknown = set(settings) - {"hidden", "levels", "batch", "std", "data", "scripted", "relative"}
    if unknown:
        raise ValueError(
            f"unknown --fit keys {sorted(unknown)} in {spec!r}; allowed: hidden, levels, batch, std, data, scripted,"
            " relative"
        )
    if settings.get("relative", "off") not in ("on", "off"):
        raise ValueError(f"--fit relative must be 'on' or 'off', got {settings['relative']!r}")
    if settings.get("std", "fixed") not in ("fixed", "learned"):
        raise ValueError(f"--fit std must be 'fixed' or 'learned', got {settings['std']!r}")
    if settings.get("data", "all") not in ("all", "in-reach"):
        raise ValueError(f"--fit data must be 'all' or 'in-reach', got {settings['data']!r}")
    c = base.config
    model = dataclasses.replace(
        c.model, dynamics_hidden=tuple(int(h) for h in settings.get("hidden", "64-64").split("-"))
    )
    if settings.get("std") == "learned":
        model = dataclasses.replace(model, fixed_std=None, min_std=0.01)
    if settings.get("relative") == "on":
        model = dataclasses.replace(model, input_differences=relative_ball(env, base.obs_size))
    training = dataclasses.replace(
        c.training,
        multi_step=int(settings.get("levels", c.training.multi_step)),
        batch_episodes=int(settings.get("batch", c.training.batch_episodes)),
        max_steps=steps,
        steps_per_stored_episode=steps,
    )
    agent = Agent(base.observation_space, base.action_space, dataclasses.replace(c, model=model, training=training))
    episodes = base.buffer.episodes[: len(base.buffer) - holdout]
    episodes += scripted_episodes(env, int(settings.get("scripted", 0)), base.action_size)
    for e in episodes:  # the normalizers see every episode, as the run's did
        agent.dynamics.update_normalizers(e.observations, e.actions, e.rewards)
    train = ReplayBuffer()
    train.episodes = [cut_at_reach(e, env) for e in episodes] if settings.get("data") == "in-reach" else episodes
    train.episodes = [e for e in train.episodes if len(e.actions) >= 2]
    start = time.perf_counter()
    fit = ModelFitter(agent.dynamics, training).fit(train, np.random.default_rng(0), torch.Generator().manual_seed(0))
    return agent, time.perf_counter() - start, fit["model_loss"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", help="agent.pt with its replay buffer (a bench run's checkpoint/agent.pt)")
    parser.add_argument("--fit", action="append", default=[], metavar="SPEC", help="fit a fresh model (see above)")
    parser.add_argument("--steps", type=int, default=3000, help="gradient steps of each --fit")
    parser.add_argument("--holdout", type=int, default=10, help="last episodes left out of each --fit")
    parser.add_argument("--env", default="TiltedPushing-v0")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    base = Agent.load(args.checkpoint)
    if args.fit and len(base.buffer) <= args.holdout:
        parser.error(f"the checkpoint has {len(base.buffer)} episodes: --holdout {args.holdout} leaves none to fit")
    env = gym.make(args.env, finger_rotation=base.action_size == 3)
    composition: dict[str, float] = {}
    if len(base.buffer):  # a published final/ agent has none
        composition = buffer_composition(base, env)
        print(
            f"{args.checkpoint}: {len(base.buffer)} episodes, {composition['steps']:.0f} steps; ball out of reach "
            f"in {composition['out_of_reach']:.1%}, on the finger in {composition['on_finger']:.1%}, at rest on it "
            f"in {composition['at_rest_on_finger']:.1%}, pushed up on it in {composition['pushed_up_on_finger']:.1%};"
            f" a ball on it is still on it a step later in {composition['stays_on_finger']:.1%}, and stays on it"
            f" for at most {composition['longest_on_finger_median']:.0f} steps in the median episode"
            f" ({composition['longest_on_finger_max']:.0f} in the longest)"
        )
    print(
        "members' imagined ball vs the real one (m, median over 5 starts and the members) after "
        + "/".join(map(str, STEPS))
        + " steps"
    )
    models: dict[str, Any] = {}

    def row(name: str, agent: Agent, note: str) -> None:
        errors = imagination_errors(agent, env)
        models[name] = errors
        cells = " | ".join(
            f"{plan} "
            + " ".join(f"{e:.3f}" for e in errors[plan])
            + " (end y {:+.3f} / {:+.3f})".format(*errors[f"{plan} end y"])
            for plan in PLANS
        )
        print(f"{name:26s} {note:26s} {cells}", flush=True)

    row("checkpoint", base, "")
    for spec in args.fit:
        agent, seconds, loss = fresh_fit(base, spec, args.steps, args.holdout, env)
        row(spec, agent, f"fit {seconds:.0f} s, loss {loss:.3g}")
    print(json.dumps({"buffer": composition, "models": models}))


if __name__ == "__main__":
    main()
