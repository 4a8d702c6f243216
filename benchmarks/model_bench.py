"""Offline model bench: how well a dynamics-model variant, fitted on a fixed buffer, imagines the ball.

    python benchmarks/model_bench.py [--variant NAME ...] [--dataset NAME ...] [--steps 10000]
                                     [--out runs/model-bench] [--threads 1]

Datasets are replay buffers of committed runs, read from the commits that still hold their checkpoints
(``git show COMMIT:PATH``, cached under ``OUT/data``): ``v1-found`` (TiltedPushing-v1 ``ai`` seed 0 at 300
episodes, a seed that went on to reach the target), ``v1-not`` (seed 1 at 300, one that never did) and
``maze`` (TiltedPushingMaze-v1 ``ai`` seed 0 at 1,000 episodes); ``v1-finger-mirror`` is seed 0 of the
finger-frame + mirror variant's own run at 300 (results/model-v1). The last 10 % of each buffer's episodes
are held out; a variant fits a fresh model on the rest for ``--steps`` gradient steps (its own settings,
the run's otherwise), with the normalizers fed the fitting episodes only. The variant ``checkpoint`` is the
run's own model as it was fitted online (150 steps after every episode), scored on the same held-out
episodes (it saw them in the run's last tenth, so its row flatters it a little).

Per variant and dataset it reports

- **open loop**: the median (over starts and members) distance between each member's imagined ball and
  the real one after 1, 3, 5, 10 and 20 steps, imagined along the held-out episodes' real actions from
  every start, split by where the ball starts: on the finger's face (|dx| < 2 cm, 1.5 < dy < 3.5 cm of
  the fingertip), within the finger's reach otherwise (ball y >= -0.20 m), out of reach;
- **scripted**: from five starts of the start row, *hold* (action 0) and *push* (full speed up) for
  the 20-step horizon, in the env and in each member's imagination: the median error after 10 steps,
  the median member's end y against the real one, and how many members' end y (median over starts) is
  at least +0.15 m under *push*;
- **holes** (the Maze): of the held-out episodes whose ball falls into a hole, from starts 3 and 5 steps
  before the fall, the fraction of members whose imagined ball enters that hole by the step after the
  fall; and, from every start of every held-out episode, the fraction of members that put the ball
  into a hole within 10 steps when the real ball falls into none;
- the fitting's seconds per gradient step and its final loss.

A variant is a list of ``--set``-style overrides of the agent's config plus the bench's own keys
(``VARIANTS`` below; ``--variant 'name:key=value,key=value'`` adds one on the command line). Writes
``OUT/<dataset>/<variant>.json`` and the fitted agent beside it as ``<variant>.pt`` (a finished variant is
not refitted: delete the JSON to refit) and prints
a Markdown table; ``--table`` prints the table of what exists without fitting, and ``--time`` only times a
gradient step of each variant, in turn in one process, so that their ratios hold on a loaded machine.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import tilted_envs  # noqa: F401  (registers the tasks)
from ai_agent import Agent
from ai_agent.config import apply_overrides
from ai_agent.training import Episode, ModelFitter, ReplayBuffer

REPO = Path(__file__).resolve().parents[1]

DATASETS: dict[str, tuple[str, str, str]] = {
    "v1-found": ("08bfd30", "results/long-v1/TiltedPushing-v1/ai/seed0/checkpoint/agent.pt", "TiltedPushing-v1"),
    "v1-not": ("08bfd30", "results/long-v1/TiltedPushing-v1/ai/seed1/checkpoint/agent.pt", "TiltedPushing-v1"),
    "maze": ("2857ac5", "results/long-maze/TiltedPushingMaze-v1/ai/seed0/checkpoint/agent.pt", "TiltedPushingMaze-v1"),
    # The finger-frame + mirror variant's own run (results/model-v1) at 300 episodes: its online model.
    "v1-finger-mirror": (
        "7756a81",
        "results/model-v1/finger-mirror/TiltedPushing-v1/ai/seed0/checkpoint/agent.pt",
        "TiltedPushing-v1",
    ),
}
"""name: (commit, path of a checkpoint agent.pt with its buffer, env id)."""

# The ball's position and velocity relative to the fingertip: observation scales 0.23 / 0.15 m (x),
# 0.265 / 0.185 m (y), 0.2 / 0.15 m/s (velocities), so column j times k is the finger in the ball's units.
_RELATIVE = "[[0,6,0.6522],[1,7,0.6981],[2,8,0.75],[3,9,0.75]]"

_FINGER = [f"model.input_differences={_RELATIVE}", f"model.relative_outputs={_RELATIVE}"]
MIRROR_OBS = {10: (0, 2, 4, 5, 6, 8), 8: (0, 2, 4, 6)}
"""Observation columns whose sign flips under x -> -x (ball and finger x and vx, the finger's yaw and rate)."""
MIRROR_ACTION = {3: (0, 2), 2: (0,)}
_MIRROR = [
    f"training.mirror_observations={list(MIRROR_OBS[10])}",
    f"training.mirror_actions={list(MIRROR_ACTION[3])}",
]
_AUTHORS = ["training.batch_episodes=32", "training.multi_step=20"]

VARIANTS: dict[str, list[str]] = {
    "checkpoint": [],
    "long": [],
    # (a) the authors' fitting budget per step: 32 windows, 20 levels (5x the cost of a step, --time: a fifth of them).
    "a-authors-budget": [*_AUTHORS, "bench.steps_factor=0.2"],
    "ab-authors-finger": [*_AUTHORS, *_FINGER, "bench.steps_factor=0.2"],
    # (b) the ball in the finger's frame, as input and as output.
    "b-finger-frame": _FINGER,
    # (c) half of every batch's windows start with the ball on the face or within reach.
    "c-balanced": ["bench.balanced_share=0.5"],
    "bc-finger-balanced": [*_FINGER, "bench.balanced_share=0.5"],
    # (d) per-dimension standardized deltas.
    "d-standardized": ["model.standardize_deltas=true"],
    # (e) a larger network (half the steps: each costs about twice).
    "be-finger-3x256": [*_FINGER, "model.dynamics_hidden=[256,256,256]", "bench.steps_factor=0.5"],
    # (f) what the bench pointed to: a learned std, the task's mirror symmetry, a 10-level loss.
    "f-learned-std": ["model.fixed_std=null", "model.min_std=0.001", "bench.steps_factor=0.5"],
    "bf-finger-learned-std": [*_FINGER, "model.fixed_std=null", "model.min_std=0.001", "bench.steps_factor=0.5"],
    "bm-finger-mirror": [*_FINGER, *_MIRROR],
    "bm-finger-mirror-doubled": [*_FINGER, "bench.mirror=1"],
    "bl10-finger-10-levels": [*_FINGER, "training.multi_step=10"],
    # The same at a tenth of the steps: how much of a variant's effect is its fitting budget.
    "long-1k": ["bench.steps_factor=0.1"],
    "b-finger-frame-1k": [*_FINGER, "bench.steps_factor=0.1"],
    "c-balanced-1k": ["bench.balanced_share=0.5", "bench.steps_factor=0.1"],
    "d-standardized-1k": ["model.standardize_deltas=true", "bench.steps_factor=0.1"],
}
"""Variant name: overrides of the run's agent config (``bench.*`` keys are the bench's own)."""

BENCH_KEYS = {"bench.balanced_share": 0.0, "bench.steps_factor": 1.0, "bench.mirror": 0.0}
"""The bench's own variant keys and their defaults: the share of each batch's windows that start with the
ball on the face or within reach (0: uniform, as the agent samples), a factor on ``--steps``, and (1) adding
each fitting episode's mirror image across the table's centre line (x -> -x: the tasks are symmetric)."""


def mirrored(e: Episode) -> Episode:
    obs, act = e.observations.copy(), e.actions.copy()
    obs[:, list(MIRROR_OBS[obs.shape[1]])] *= -1
    act[:, list(MIRROR_ACTION[act.shape[1]])] *= -1
    return Episode(obs, act, e.rewards.copy())


STEPS = (1, 3, 5, 10, 20)
FACE_DX, FACE_DY = 0.02, (0.015, 0.035)
REACH_Y = -0.20
STARTS_X = (-0.1, -0.05, 0.0, 0.05, 0.1)
START_Y, FINGER_OFFSET = -0.15, 0.03
CATEGORIES = ("face", "reach", "out")


# ---------------------------------------------------------------------------------------------- data
def load_dataset(name: str, out: Path) -> tuple[Agent, str]:
    commit, path, env_id = DATASETS[name]
    cached = out / "data" / f"{name}.pt"
    if not cached.exists():
        cached.parent.mkdir(parents=True, exist_ok=True)
        blob = subprocess.run(["git", "show", f"{commit}:{path}"], cwd=REPO, capture_output=True, check=True).stdout
        cached.write_bytes(blob)
    return Agent.load(cached), env_id


class Geometry:
    """Ball and fingertip positions (m) from raw observations of a tilted task."""

    def __init__(self, env: gym.Env, obs_size: int) -> None:
        self.half = np.array(env.unwrapped.layout.accessible_half_extents)
        self.finger = np.array(env.unwrapped.finger_limits)
        self.finger_cols = [6, 7] if obs_size == 10 else [4, 5]
        self.layout = env.unwrapped.layout

    def ball(self, obs: np.ndarray) -> np.ndarray:
        return obs[..., :2] * self.half

    def category(self, obs: np.ndarray) -> np.ndarray:
        """0 on the face, 1 within reach, 2 out of reach, per observation row."""
        d = self.ball(obs) - obs[..., self.finger_cols] * self.finger
        face = (np.abs(d[..., 0]) < FACE_DX) & (d[..., 1] > FACE_DY[0]) & (d[..., 1] < FACE_DY[1])
        out = self.ball(obs)[..., 1] < REACH_Y
        return np.where(face, 0, np.where(out, 2, 1))

    def hole(self, ball: np.ndarray) -> np.ndarray:
        """Hole index (-1: none) of each ball position ``[..., 2]`` (m)."""
        flat = ball.reshape(-1, 2)
        return np.array([self.layout.hole_index(float(x), float(y)) for x, y in flat]).reshape(ball.shape[:-1])


def balanced_buffer(episodes: list[Episode], geometry: Geometry, share: float) -> ReplayBuffer:
    """A buffer whose windows start on the face or within reach in ``share`` of each batch."""

    class Balanced(ReplayBuffer):
        def sample_windows(self, batch: int, window: int, rng: np.random.Generator) -> Any:
            near = round(share * batch)
            picks = [(k, int(rng.choice(starts_near[k]))) for k in rng.choice(has_near, size=near)]
            picks += [(int(k), int(rng.integers(0, len(self.episodes[k].actions)))) for k in
                      rng.choice(len(self.episodes), size=batch - near)]  # fmt: skip
            return self.windows(picks, window)

    buffer = Balanced()
    buffer.episodes = episodes
    starts_near = {k: np.nonzero(geometry.category(e.observations[:-1]) < 2)[0] for k, e in enumerate(episodes)}
    has_near = np.array([k for k, s in starts_near.items() if len(s)])
    return buffer


# ---------------------------------------------------------------------------------------------- fitting
def fit_variant(base: Agent, overrides: list[str], steps: int, train: list[Episode], geometry: Geometry) -> tuple[
        Agent, dict[str, float]]:  # fmt: skip
    bench = dict(BENCH_KEYS)
    agent_overrides = []
    for item in overrides:
        key, value = item.split("=", 1)
        if key.startswith("bench."):
            if key not in bench:
                raise ValueError(f"unknown bench key {key!r}; allowed: {sorted(bench)}")
            bench[key] = float(value)
        else:
            agent_overrides.append(item)
    config = apply_overrides(copy.deepcopy(base.config), agent_overrides)
    steps = int(steps * bench["bench.steps_factor"])
    config.training = dataclasses.replace(config.training, max_steps=steps, steps_per_stored_episode=steps)
    agent = Agent(base.observation_space, base.action_space, config)
    if bench["bench.mirror"]:  # every episode and its mirror image (the agent's option mirrors half the windows)
        train = train + [mirrored(e) for e in train]
    for e in train:
        agent.dynamics.update_normalizers(e.observations, e.actions, e.rewards)
    if bench["bench.balanced_share"] > 0:
        buffer = balanced_buffer(train, geometry, bench["bench.balanced_share"])
    else:
        buffer = ReplayBuffer()
        buffer.episodes = list(train)
    start = time.perf_counter()
    fit = ModelFitter(agent.dynamics, config.training).fit(
        buffer, np.random.default_rng(0), torch.Generator().manual_seed(0)
    )
    seconds = time.perf_counter() - start
    return agent, {"fit_s": seconds, "step_ms": 1000 * seconds / max(steps, 1), "loss": fit["model_loss"],
                   "steps": float(steps)}  # fmt: skip


# ---------------------------------------------------------------------------------------------- scoring
@torch.no_grad()
def member_rollouts(agent: Agent, starts: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Each member's mean open-loop prediction: raw starts ``[B, S]``, env actions ``[B, H, A]`` -> raw
    states ``[E, B, H + 1, S]`` (clipped like the imagined states)."""
    d = agent.dynamics
    s = d.normalize_obs(torch.as_tensor(starts, dtype=torch.float32))
    a = d.normalize_action(torch.as_tensor(actions, dtype=torch.float32))
    return agent.imagination.raw(agent.imagination.member_means(s, a)).numpy()


def open_loop(agent: Agent, held_out: list[Episode], geometry: Geometry) -> dict[str, Any]:
    """Ball errors (m) after each of ``STEPS`` along the held-out episodes' real actions, by start category."""
    horizon = max(STEPS)
    errors: dict[str, dict[int, list[np.ndarray]]] = {c: {k: [] for k in STEPS} for c in CATEGORIES}
    counts = dict.fromkeys(CATEGORIES, 0)
    for e in held_out:
        t_len = len(e.actions)
        starts = np.arange(t_len)
        acts = np.zeros((t_len, horizon, e.actions.shape[1]), dtype=np.float32)
        for t in starts:
            chunk = e.actions[t : t + horizon]
            acts[t, : len(chunk)] = chunk
        imagined = geometry.ball(member_rollouts(agent, e.observations[:-1], acts))  # [E, T, H + 1, 2]
        category = geometry.category(e.observations[:-1])
        real = geometry.ball(e.observations)
        for t in starts:
            c = CATEGORIES[category[t]]
            counts[c] += 1
            for k in STEPS:
                if t + k <= t_len:
                    errors[c][k].append(np.linalg.norm(imagined[:, t, k] - real[t + k], axis=-1))
    out: dict[str, Any] = {"starts": counts}
    for c in CATEGORIES:
        out[c] = [float(np.median(np.concatenate(errors[c][k]))) if errors[c][k] else float("nan") for k in STEPS]
    return out


def scripted(agent: Agent, env: gym.Env, geometry: Geometry) -> dict[str, Any]:
    """Hold and push from the start row: error after 10 steps, end y (median member / real), members whose
    end y reaches +0.15 m."""
    horizon = agent.config.planner.horizon
    out: dict[str, Any] = {}
    for name, push in (("hold", 0.0), ("push", 1.0)):
        action = np.zeros(agent.action_size, dtype=np.float32)
        action[1] = push
        errors, imagined_end, real_end = [], [], []
        for x in STARTS_X:
            options = {"ball_position": (x, START_Y), "finger_position": (x, START_Y - FINGER_OFFSET)}
            obs, _ = env.reset(seed=1, options=options)
            real = np.array([env.step(action)[4]["ball_position"][:2] for _ in range(horizon)])  # [H, 2]
            plan = np.tile(action, (1, horizon, 1))
            imagined = geometry.ball(member_rollouts(agent, obs[None], plan))[:, 0, 1:]  # [E, H, 2]
            errors.append(np.linalg.norm(imagined[:, 9] - real[9], axis=-1))
            imagined_end.append(imagined[:, -1, 1])
            real_end.append(real[-1, 1])
        member_end = np.median(np.stack(imagined_end), axis=0)  # [E]: each member's median over starts
        out[name] = {
            "error_10": float(np.median(np.concatenate(errors))),
            "end_y": float(np.median(member_end)),
            "real_end_y": float(np.median(real_end)),
            "members_high": int(np.sum(member_end >= 0.15)),
        }
    return out


def holes(agent: Agent, held_out: list[Episode], geometry: Geometry) -> dict[str, Any]:
    """Does the imagined ball fall where the real one does, and not where it does not."""
    hits: dict[int, list[float]] = {3: [], 5: []}
    false_alarm = []
    for e in held_out:
        real_hole = geometry.hole(geometry.ball(e.observations))  # [T + 1]
        fallen = np.nonzero(real_hole >= 0)[0]
        if len(fallen):
            fall, hole = int(fallen[0]), int(real_hole[fallen[0]])
            for lead in hits:
                start = fall - lead
                if start < 0:
                    continue
                steps = min(lead + 1, len(e.actions) - start)
                imagined = member_rollouts(agent, e.observations[start][None], e.actions[None, start : start + steps])
                entered = geometry.hole(geometry.ball(imagined[:, 0, 1:])) == hole  # [E, steps]
                hits[lead].append(float(np.mean(entered.any(axis=1))))
        # False alarms: starts from which the real ball falls into no hole within 10 steps.
        t_len = len(e.actions)
        for start in range(0, t_len - 10 + 1, 2):
            if (real_hole[start : start + 11] >= 0).any():
                continue
            imagined = member_rollouts(agent, e.observations[start][None], e.actions[None, start : start + 10])
            false_alarm.append(float(np.mean((geometry.hole(geometry.ball(imagined[:, 0, 1:])) >= 0).any(axis=1))))
    return {
        "falls": len(hits[3]),
        "hit_3": float(np.mean(hits[3])) if hits[3] else float("nan"),
        "hit_5": float(np.mean(hits[5])) if hits[5] else float("nan"),
        "false_alarm": float(np.mean(false_alarm)) if false_alarm else float("nan"),
    }


def score(agent: Agent, held_out: list[Episode], env: gym.Env, geometry: Geometry, maze: bool) -> dict[str, Any]:
    out = {"open_loop": open_loop(agent, held_out, geometry), "scripted": scripted(agent, env, geometry)}
    if maze:
        out["holes"] = holes(agent, held_out, geometry)
    return out


# ---------------------------------------------------------------------------------------------- table
def table(results: dict[str, dict[str, dict[str, Any]]]) -> str:
    lines = [
        "| dataset | variant | face 1/3/5/10/20 (cm) | reach 1/3/5/10/20 (cm) | out 5/20 (cm) | hold 10-step err,"
        " end y (real) | push 10-step err, end y (real), members >= +0.15 | holes hit 3/5, false | steps | ms/step |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for dataset, variants in results.items():
        for name, r in variants.items():
            ol, sc = r["open_loop"], r["scripted"]
            cm = lambda xs: " / ".join(f"{100 * x:.1f}" for x in xs)  # noqa: E731
            h, p = sc["hold"], sc["push"]
            hole = r.get("holes")
            hole_cell = f"{hole['hit_3']:.2f} / {hole['hit_5']:.2f}, {hole['false_alarm']:.2f}" if hole else ""
            step = f"{r['fit']['steps']:.0f} | {r['fit']['step_ms']:.1f}" if "fit" in r else "online |"
            lines.append(
                f"| {dataset} | {name} | {cm(ol['face'])} | {cm(ol['reach'])} | {cm([ol['out'][2], ol['out'][4]])} |"
                f" {100 * h['error_10']:.1f} cm, {h['end_y']:+.3f} ({h['real_end_y']:+.3f}) |"
                f" {100 * p['error_10']:.1f} cm, {p['end_y']:+.3f} ({p['real_end_y']:+.3f}), {p['members_high']} |"
                f" {hole_cell} | {step} |"
            )
    return "\n".join(lines)


def step_costs(base: Agent, variants: list[tuple[str, list[str]]], train: list[Episode], geometry: Geometry,
               steps: int = 20, plans: int = 4, rounds: int = 3) -> dict[str, tuple[float, float]]:  # fmt: skip
    """Milliseconds per gradient step and per planned step (``Agent.act`` from held-out states, the run's
    planner) of each variant, measured side by side in one process: the variants in turn, ``rounds`` times,
    the median of the rounds, so that their ratios do not depend on the load."""
    times: dict[str, list[tuple[float, float]]] = {name: [] for name, _ in variants}
    states = [e.observations[0] for e in train[-plans:]]
    for _ in range(rounds):
        for name, overrides in variants:
            if name == "checkpoint":
                continue
            timed = [o for o in overrides if not o.startswith("bench.steps_factor")]
            agent, fit = fit_variant(base, timed, steps, train, geometry)
            agent.episodes_seen = len(train)  # past the random episodes: act() plans
            start = time.perf_counter()
            for obs in states:
                agent.act(obs)
            times[name].append((fit["step_ms"], 1000 * (time.perf_counter() - start) / len(states)))
    return {
        name: (float(np.median([t[0] for t in ts])), float(np.median([t[1] for t in ts])))
        for name, ts in times.items()
        if ts
    }


def parse_variant(text: str) -> tuple[str, list[str]]:
    if text in VARIANTS:
        return text, VARIANTS[text]
    if ":" not in text:
        raise SystemExit(f"unknown variant {text!r}; known: {', '.join(VARIANTS)}, or 'name:key=value,...'")
    name, spec = text.split(":", 1)
    return name, [s for s in _split_top(spec) if s]


def _split_top(spec: str) -> list[str]:
    """Split ``spec`` at the commas outside brackets."""
    parts, depth, current = [], 0, ""
    for ch in spec:
        depth += int(ch in "[(") - int(ch in "])")
        if ch == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += ch
    return [*parts, current]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variant", action="append", default=None, help="a name of VARIANTS or 'name:k=v,...'")
    parser.add_argument("--dataset", action="append", default=None, choices=list(DATASETS))
    parser.add_argument("--steps", type=int, default=10_000, help="gradient steps of each fresh fit")
    parser.add_argument("--holdout", type=float, default=0.1, help="share of the last episodes held out")
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "model-bench")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--table", action="store_true", help="print the table of what exists, fit nothing")
    parser.add_argument(
        "--time", action="store_true", help="only time a gradient step of each variant, side by side (ratios)"
    )
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if not 0 < args.holdout < 1:
        parser.error(f"--holdout must lie in (0, 1), got {args.holdout}")
    torch.set_num_threads(args.threads)
    variants = [parse_variant(v) for v in (args.variant or ["checkpoint", "long"])]
    datasets = args.dataset or list(DATASETS)
    results: dict[str, dict[str, dict[str, Any]]] = {}
    for dataset in datasets:
        results[dataset] = {}
        folder = args.out / dataset
        if args.table:
            order = {name: k for k, name in enumerate(VARIANTS)}
            for f in sorted(folder.glob("*.json"), key=lambda f: (order.get(f.stem, len(order)), f.stem)):
                results[dataset][f.stem] = json.loads(f.read_text())
            continue
        base, env_id = load_dataset(dataset, args.out)
        env = gym.make(env_id)
        geometry = Geometry(env, base.obs_size)
        cut = round(len(base.buffer) * (1 - args.holdout))
        train, held_out = base.buffer.episodes[:cut], base.buffer.episodes[cut:]
        if args.time:
            costs = step_costs(base, variants, train, geometry)
            first = next(iter(costs.values()))
            for name, (fit_ms, plan_ms) in costs.items():
                print(
                    f"{dataset} {name}: {fit_ms:.1f} ms per gradient step ({fit_ms / first[0]:.2f}x the first),"
                    f" {plan_ms:.0f} ms per planned step ({plan_ms / first[1]:.2f}x)"
                )
            continue
        for name, overrides in variants:
            path = folder / f"{name}.json"
            if path.exists():
                results[dataset][name] = json.loads(path.read_text())
                continue
            if name == "checkpoint":
                agent, fit = base, None
            else:
                agent, fit = fit_variant(base, overrides, args.steps, train, geometry)
            r = score(agent, held_out, env, geometry, maze="Maze" in env_id)
            r["overrides"] = overrides
            folder.mkdir(parents=True, exist_ok=True)
            if fit is not None:
                r["fit"] = fit
                agent.save(folder / f"{name}.pt")  # the fitted model, for a closer look
            path.write_text(json.dumps(r, indent=1))
            results[dataset][name] = r
            print(f"{dataset} {name}: done" + (f" ({fit['fit_s']:.0f} s fitting)" if fit else ""), file=sys.stderr,
                  flush=True)  # fmt: skip
    if not args.time:
        print(table(results))


if __name__ == "__main__":
    main()
