"""What the MPC agent imagines, drawn over the rendered table: each member's predicted ball path for the plan
being executed, beside the ball's real path.

    python -m baselines.imagined RUN_FOLDER [--out imagined.gif] [--seed 7]

``RUN_FOLDER`` is a bench run of an MPC agent (``<bench>/<task>/<ai|non-intrinsic>/seed<k>``); its latest
checkpoint is loaded and one evaluation episode (information term off) is recorded. Each frame shows the
state after a step, the plan that chose that step's action as each member imagines it (coloured dots, one
colour per member), and the ball's real path so far (white). The bench's end-of-training GIFs of the MPC
agents carry the same overlay.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["MEMBER_COLORS", "add_imagined_markers", "record"]

MEMBER_COLORS = [
    (0.12, 0.47, 0.71),
    (1.0, 0.5, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.4, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.5, 0.5, 0.5),
]


def add_imagined_markers(env: Any, agent: Any, real_path: list[np.ndarray]) -> None:
    """Markers for the next ``env.render()``: the members' imagined ball paths and the real one (white).

    ``env`` is a rendering TiltedPushing env (``render_mode="rgb_array"``), ``agent`` an ``ai_agent.Agent``
    that has just planned; ``real_path`` the ball's table-frame positions so far.
    """
    import mujoco

    base = env.unwrapped
    viewer = base.mujoco_renderer._get_viewer(base.render_mode)  # markers are cleared after every render
    half = np.asarray(base.layout.accessible_half_extents, dtype=np.float64)
    # Observation rows 0 and 1 are the ball's table-frame x and y divided by the accessible half-extents.
    imagined = agent.imagined_observations()[..., :2] * half  # [E, H + 1, 2]
    radius = base.ball_radius

    def marker(xy: np.ndarray, rgba: tuple[float, ...], size: float) -> None:
        xyz = np.array([xy[0], xy[1], radius])
        viewer.add_marker(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=base.table_to_world(xyz),
            size=np.full(3, size),
            rgba=np.array(rgba),
        )

    for member, path in enumerate(imagined):
        color = MEMBER_COLORS[member % len(MEMBER_COLORS)]
        for xy in path[1:]:
            marker(xy, (*color, 0.8), 0.006)
    for xy in real_path:
        marker(np.asarray(xy), (1.0, 1.0, 1.0, 0.9), 0.005)


def record(run_folder: Path, out: Path, seed: int = 2_000_000, size: int = 480) -> dict[str, Any]:
    """One evaluation episode of the run's latest checkpoint with the imagined paths drawn, as a GIF."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from ai_agent.config import AgentConfig
    from ai_agent.files import write_gif
    from baselines.agents.mpc import MPCTrainer
    from baselines.config import SAC_AGENTS

    config = json.loads((run_folder / "config.json").read_text())
    if config["agent"] in SAC_AGENTS:
        raise ValueError(f"{run_folder} is a {config['agent']} run: only the MPC agents imagine (ai, non-intrinsic)")
    folders = [run_folder / name for name in ("checkpoint", "checkpoint.old")]
    checkpoint = next((f for f in folders if (f / "agent.pt").exists()), None)
    if checkpoint is None:
        raise FileNotFoundError(f"{run_folder} holds no checkpoint/agent.pt yet")
    trainer = MPCTrainer(config["task"], AgentConfig.from_dict(config["agent_config"]), render_size=size)
    trainer.load(checkpoint)
    result = trainer.evaluate(seed, render=True)
    trainer.close()
    write_gif(result.frames, out, fps=4)
    return {
        "return": result.ret,
        "success": result.success,
        "episodes_trained": trainer.agent.episodes_seen,
        "frames": len(result.frames),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m baselines.imagined", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run", type=Path, help="a bench run folder of an MPC agent")
    parser.add_argument("--out", type=Path, default=Path("imagined.gif"))
    parser.add_argument("--seed", type=int, default=2_000_000, help="the episode's reset seed")
    parser.add_argument("--size", type=int, default=480, help="frame width and height in pixels")
    args = parser.parse_args(argv)
    if not (args.run / "config.json").exists():
        parser.error(f"{args.run} is not a bench run folder (no config.json)")
    try:
        result = record(args.run, args.out, args.seed, args.size)
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    print(
        f"{args.out}: {result['frames']} frames, return {result['return']:.3f}, success {result['success']}, "
        f"agent trained {result['episodes_trained']} episodes"
    )


if __name__ == "__main__":
    main()
