"""Recordings of an env as animated GIFs: the one GIF writer of the agent's and the bench's commands
(``python -m ai_agent eval --record``, the bench's ``eval.gif``, ``baselines.evaluate``, ``baselines.imagined``).

Written atomically through ``ai_agent.files``, so that a run killed while it records leaves no half a GIF.
``tilted_envs`` keeps its own few-line writer for its demo: the env package depends on no agent's.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ai_agent.files import atomic_write

__all__ = ["render_fps", "write_gif"]


def render_fps(env: Any) -> float:
    """The frame rate a recording of ``env`` plays at in real time: its ``metadata["render_fps"]`` (the tilted
    tasks set it from their control interval), else 30, what Gymnasium's video recorder assumes."""
    fps = env.metadata.get("render_fps")
    return float(fps) if fps else 30.0


def write_gif(frames: list[Any], path: str | Path, fps: float) -> None:
    """Rendered ``rgb_array`` frames as a looping animated GIF at ``fps`` frames per second (atomically).

    Needs Pillow (``pip install pillow``; the bench installs it), imported only here.
    """
    try:
        from PIL import Image
    except ImportError:
        raise ImportError("writing a GIF needs Pillow: pip install pillow") from None
    if not frames:
        raise ValueError(f"no frames to write to {path}")
    images = [Image.fromarray(frame) for frame in frames]
    duration = max(1, round(1000 / fps))

    def save(tmp: Path) -> None:
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=duration, loop=0)

    atomic_write(path, save)
