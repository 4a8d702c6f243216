"""Evaluate any run of the bench (ai, non-intrinsic, sac, sac-her) from its latest checkpoint, or a finished
run from its published agent (``final/``, all that a clone of a repository keeps of it).

    python -m baselines.evaluate RUN_FOLDER [--episodes 10] [--seed 3000000] [--record out.gif] [--human]
                                [--threads 1] [--no-progress]

``RUN_FOLDER`` is ``<bench>/<task>/<agent>/seed<k>``. Episode k resets with ``seed + k`` (the default
3,000,000 lies beyond the seeds training and the bench's evaluations use). The MPC agents plan with the
information term off; the SAC agents act with their deterministic policy; SAC + HER is asked for the task's
target. Prints the mean ± std return and the success rate (the ball in the target zone at some step).
``--record`` writes the first episode as a GIF (with the MPC agents' imagined paths drawn), ``--human``
shows every episode in MuJoCo's viewer (needs a display).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ai_agent.cli import THREADS_HELP, has_display, positive_int
from ai_agent.episodes import HELD_OUT_SEED
from baselines.learners import load_learner, read_run_config

__all__ = ["evaluate_run", "load_learner", "main", "read_run_config"]


def evaluate_run(
    run_folder: Path,
    episodes: int = 10,
    seed: int = HELD_OUT_SEED,
    record: Path | None = None,
    human: bool = False,
    size: int = 480,
    threads: int = 1,
    progress: bool = False,
) -> dict[str, Any]:
    """Mean and std of the return and the success rate over ``episodes`` seeded evaluation episodes.

    ``threads``: torch's CPU threads while it runs (1, as the bench's jobs: more oversubscribes a machine
    whose cores are busy training); the caller's setting is restored when it returns. ``progress``: a
    progress bar over the episodes."""
    from ai_agent.cli import torch_threads

    with torch_threads(threads):  # process-wide: restored on return, a library call leaves no trace
        return _evaluate(run_folder, episodes, seed, record, human, size, progress)


def _evaluate(
    run_folder: Path, episodes: int, seed: int, record: Path | None, human: bool, size: int, progress: bool
) -> dict[str, Any]:
    import gymnasium as gym
    from tqdm import tqdm

    learner = load_learner(run_folder, size)
    if human:
        learner.env.close()
        learner.env = gym.make(getattr(learner, "eval_task", learner.task), render_mode="human")
    returns, successes = [], []
    for k in tqdm(range(episodes), desc="evaluate", unit="ep", disable=not progress, dynamic_ncols=True):
        result = learner.evaluate(seed + k, render=record is not None and k == 0)
        if record is not None and result.frames:
            from ai_agent.gif import render_fps, write_gif

            write_gif(result.frames, record, fps=render_fps(learner.env))
        returns.append(result.ret)
        successes.append(result.success)
    learner.close()
    return {
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns, ddof=1)) if episodes > 1 else 0.0,
        "success_rate": float(np.mean(successes)),
        "episodes": episodes,
        "returns": [float(r) for r in returns],
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.evaluate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run", type=Path, help="a bench run folder: <bench>/<task>/<agent>/seed<k>")
    parser.add_argument("--episodes", type=positive_int, default=10)
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="episode k resets with seed + k")
    parser.add_argument("--record", type=Path, help="write the first episode as a GIF")
    parser.add_argument("--human", action="store_true", help="watch in MuJoCo's viewer (needs a display)")
    parser.add_argument("--size", type=positive_int, default=480, help="GIF frame width and height in pixels")
    parser.add_argument("--threads", type=positive_int, default=1, help=THREADS_HELP)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.human and not has_display():
        parser.error("--human needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); use --record out.gif")
    try:
        result = evaluate_run(
            args.run, args.episodes, args.seed, args.record, args.human, args.size, args.threads, not args.no_progress
        )
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    last = args.seed + args.episodes - 1
    print(
        f"{args.run}: return {result['return_mean']:.4f} ± {result['return_std']:.4f}, success "
        f"{result['success_rate']:.2f} over {args.episodes} episodes (seeds {args.seed}..{last})"
        + (f"; first episode in {args.record}" if args.record else "")
    )


if __name__ == "__main__":
    main()
