"""Command line: ``python -m ai_agent train --env Pendulum-v1 --episodes 15 --preset fast --out runs/demo``."""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

import gymnasium as gym
import torch

from ai_agent.config import PRESETS, make_config
from ai_agent.loop import RunConfig, run

AGENTS = ("ai", "non-intrinsic")
DEFAULT_PRESET = "fast"
"""The CLI's preset, the same as ``Agent``'s default."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ai_agent", description="Active-inference MPC agent")
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train an agent on a Gymnasium env (resumes if --out has a checkpoint)")
    train.add_argument("--env", required=True, help="any registered id with Box spaces, e.g. Pendulum-v1")
    train.add_argument("--episodes", type=_positive_int, default=15)
    train.add_argument("--preset", default=DEFAULT_PRESET, choices=sorted(PRESETS), help="default: %(default)s")
    train.add_argument("--agent", default="ai", choices=AGENTS, help="non-intrinsic: information term off")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--out", type=Path, required=True)
    train.add_argument("--eval-every", type=_positive_int, default=5)
    train.add_argument("--device", default="cpu", choices=("cpu", "cuda"))
    train.add_argument("--threads", type=_positive_int, default=None, help="torch threads (default: torch's choice)")
    train.add_argument("--max-episode-steps", type=_positive_int, default=None)
    train.add_argument(
        "--import",
        dest="imports",
        action="append",
        default=[],
        help="a module to import first (registers envs), e.g. tilted_envs",
    )
    train.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value, e.g. --set planner.iterations=6 (repeatable)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    for module in args.imports:
        __import__(module)
    if args.env not in gym.registry:
        # A "module:Id" form imports the module; anything else must be registered.
        try:
            gym.spec(args.env)
        except Exception as e:
            hint = " (the tilted tasks register with --import tilted_envs)" if args.env.startswith("Tilted") else ""
            parser.error(f"--env {args.env!r} is not a registered Gymnasium id{hint} ({e})")
    try:
        config = make_config(args.preset, args.overrides)
    except ValueError as e:
        parser.error(str(e))
    config.seed, config.device = args.seed, args.device
    if args.agent == "non-intrinsic":
        config.objective.intrinsic = False
    if args.device == "cuda" and not torch.cuda.is_available():
        parser.error("--device cuda was asked for but no CUDA device is available")
    out: Path = args.out
    fresh = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        parser.error(f"cannot create --out {out}: {e}")
    if not os.access(out, os.W_OK):
        parser.error(f"--out {out} is not writable")
    if args.threads:
        torch.set_num_threads(args.threads)

    from tqdm import tqdm

    bar = tqdm(total=args.episodes, unit="ep", dynamic_ncols=True, desc=f"{args.agent} {args.env}")
    existing = out / "metrics.csv"
    done = max(0, sum(1 for _ in existing.open()) - 1) if existing.exists() else 0
    bar.update(min(done, args.episodes))

    def progress(row: dict[str, float]) -> None:
        bar.set_postfix(
            ret=f"{row['return']:.1f}",
            eval=f"{row['eval_return']:.1f}",
            plan_hz=f"{row['planning_hz']:.1f}",
            refresh=False,
        )
        bar.update(1)

    run_config = RunConfig(
        env_id=args.env,
        episodes=args.episodes,
        out=out,
        seed=args.seed,
        eval_every=args.eval_every,
        max_episode_steps=args.max_episode_steps,
    )
    try:
        rows = run(run_config, config, progress)
    except (ValueError, TypeError) as e:  # bad spaces or settings, found when the env and agent are built
        bar.close()
        if fresh and out.is_dir() and not (out / "checkpoint.pt").exists():
            shutil.rmtree(out)  # leave no half-made run folder behind
        parser.error(str(e))
    bar.close()
    if done >= args.episodes:
        print(f"{out} is complete: it holds {done} episodes (asked for {args.episodes}); nothing to train")
    last = rows[-1]
    print(f"done: {len(rows)} episodes, last return {last['return']:.2f}; metrics in {out / 'metrics.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
