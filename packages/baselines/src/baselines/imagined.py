"""What the MPC agent imagines, drawn over the rendered table: each member's predicted ball path for the plan
being executed, beside the ball's real path.

    python -m baselines.imagined RUN_FOLDER [--out imagined.gif] [--seed 7] [--threads 1]

``RUN_FOLDER`` is a bench run of an MPC agent (``<bench>/<task>/<ai|non-intrinsic>/seed<k>``); its latest
checkpoint (or, of a finished run, its published ``final/`` agent) is loaded and one evaluation episode
(information term off) is recorded. Each frame shows the state after a step, the plan that chose that step's
action as each member imagines it (coloured dots, one colour per member), and the ball's real path so far
(white). The bench's end-of-training GIFs of the MPC agents carry the same overlay.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ai_agent.cli import THREADS_HELP, positive_int
from ai_agent.episodes import GIF_SEED_OFFSET

__all__ = ["main", "record"]


def record(
    run_folder: Path, out: Path, seed: int = GIF_SEED_OFFSET, size: int = 480, threads: int = 1
) -> dict[str, Any]:
    """One evaluation episode of the run's latest checkpoint (else its published agent) with the imagined paths
    drawn, as a GIF. ``threads``: torch's CPU threads while it runs; the caller's setting is restored."""
    from ai_agent.cli import torch_threads

    with torch_threads(threads):
        return _record(run_folder, out, seed, size)


def _record(run_folder: Path, out: Path, seed: int, size: int) -> dict[str, Any]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    # The drawing is the MPC learner's (its evaluation frames carry it): this module uses it, never the reverse.
    from ai_agent.gif import render_fps, write_gif
    from ai_agent.loop import PUBLISHED, RUN_STATE
    from baselines.config import SAC_AGENTS
    from baselines.learners import agent_folder, make_learner, read_run_config

    config = read_run_config(run_folder)
    if config["agent"] in SAC_AGENTS:
        raise ValueError(f"{run_folder} is a {config['agent']} run: only the MPC agents imagine (ai, non-intrinsic)")
    checkpoint = agent_folder(run_folder)
    if checkpoint is None:
        raise FileNotFoundError(
            f"{run_folder} holds no complete checkpoint yet (checkpoint/{RUN_STATE}) and no published agent "
            f"({PUBLISHED}/)"
        )
    learner = make_learner(
        config["task"], config["agent"], config["agent_config"], config["seed"], config["episodes"], render_size=size
    )
    learner.load(checkpoint)
    result = learner.evaluate(seed, render=True)
    fps = render_fps(learner.env)
    learner.close()
    write_gif(result.frames, out, fps=fps)
    return {
        "return": result.ret,
        "success": result.success,
        "episodes_trained": learner.agent.episodes_seen,
        "frames": len(result.frames),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.imagined", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run", type=Path, help="a bench run folder of an MPC agent")
    parser.add_argument("--out", type=Path, default=Path("imagined.gif"))
    parser.add_argument(
        "--seed", type=int, default=GIF_SEED_OFFSET, help="the episode's reset seed (default: %(default)s)"
    )
    parser.add_argument("--size", type=positive_int, default=480, help="frame width and height in pixels")
    parser.add_argument("--threads", type=positive_int, default=1, help=THREADS_HELP)
    args = parser.parse_args(argv)
    try:
        result = record(args.run, args.out, args.seed, args.size, args.threads)
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    print(
        f"{args.out}: {result['frames']} frames, return {result['return']:.3f}, success {result['success']}, "
        f"agent trained {result['episodes_trained']} episodes"
    )


if __name__ == "__main__":
    main()
