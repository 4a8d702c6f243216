"""Watch or record an episode.

    python -m tilted_envs.demo --env TiltedPushingMaze-v0 --policy scripted --record demo.gif
    python -m tilted_envs.demo --env TiltedPushing-v0 --snapshot table.png
    python -m tilted_envs.demo --env TiltedPushing-v0 --policy random --human

Rendering is offscreen (set ``MUJOCO_GL=egl`` on a machine without a display); ``--human`` opens MuJoCo's
viewer instead. Writing GIF/PNG files needs Pillow (``pip install tilted-envs[demo]``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import tilted_envs
from tilted_envs.scripted import ScriptedPusher, WaypointPusher
from tilted_envs.tilted_pushing import _has_display

POLICIES = ("scripted", "random")


def make_policy(env: gym.Env, name: str) -> Any:
    """A callable obs -> action: the scripted controller that fits the task, or uniform random actions."""
    if name == "random":
        return lambda obs: env.action_space.sample()
    unwrapped = env.unwrapped
    assert isinstance(unwrapped, tilted_envs.TiltedPushingEnv)
    return WaypointPusher(unwrapped) if unwrapped.layout.holes else ScriptedPusher(unwrapped)


def run_episode(env: gym.Env, policy: Any, seed: int) -> tuple[list[np.ndarray], float, bool]:
    """One episode; returns the rendered frames (if rgb_array), the return and whether it succeeded."""
    frames = []
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    if hasattr(policy, "reset"):
        policy.reset()
    if env.render_mode == "rgb_array":
        frames.append(np.asarray(env.render()))
    total, success = 0.0, False
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += float(reward)
        success |= bool(info["is_success"])
        if env.render_mode == "rgb_array":
            frames.append(np.asarray(env.render()))
        if terminated or truncated:
            return frames, total, success


def _pillow() -> Any:
    try:
        from PIL import Image
    except ImportError as e:  # pragma: no cover - depends on the install
        raise SystemExit("writing images needs Pillow: pip install 'tilted-envs[demo]'") from e
    return Image


def save_gif(frames: list[np.ndarray], path: Path, fps: float) -> None:
    image = _pillow()
    images = [image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def save_png(frame: np.ndarray, path: Path) -> None:
    _pillow().fromarray(frame).save(path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tilted_envs.demo", description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="TiltedPushingMaze-v0", help="a registered task id")
    parser.add_argument("--policy", default="scripted", choices=POLICIES)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--record", type=Path, help="write the episodes as an animated GIF")
    parser.add_argument("--snapshot", type=Path, help="write a PNG of the task (a mid-episode frame)")
    parser.add_argument("--human", action="store_true", help="open MuJoCo's viewer instead of rendering offscreen")
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=400)
    args = parser.parse_args(argv)

    if args.env not in gym.registry:
        known = sorted(k for k in gym.registry if k.startswith("TiltedPushing"))
        parser.error(f"--env {args.env!r} is not registered; known tilted tasks: {', '.join(known)}")
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    for path in (args.record, args.snapshot):
        if path is not None and not os.access(path.parent.resolve(), os.W_OK):
            parser.error(f"cannot write {path}: folder {path.parent.resolve()} is not writable")

    if args.human and sys.platform.startswith("linux") and not _has_display():
        # The env would warn and show nothing (its render() without a display): a command asked for a window.
        parser.error("--human needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); use --record out.gif")

    render_mode = "human" if args.human else ("rgb_array" if args.record or args.snapshot else None)
    kwargs: dict[str, Any] = {"render_mode": render_mode}
    if render_mode == "rgb_array":
        kwargs.update(width=args.width, height=args.height)
    env = gym.make(args.env, **kwargs)
    policy = make_policy(env, args.policy)
    all_frames: list[np.ndarray] = []
    for k in range(args.episodes):
        frames, total, success = run_episode(env, policy, args.seed + k)
        all_frames += frames
        print(f"episode {k}: return {total:.3f}, success {success}")
    if args.record is not None:
        save_gif(all_frames, args.record, fps=env.metadata["render_fps"])
        print(f"wrote {args.record} ({len(all_frames)} frames)")
    if args.snapshot is not None:
        save_png(all_frames[min(len(all_frames) - 1, 12)], args.snapshot)
        print(f"wrote {args.snapshot}")
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
