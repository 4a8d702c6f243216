"""Offscreen rendering (MUJOCO_GL=egl) shows the table, its tilt, the holes and the target zone."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from tilted_envs import demo


def _frame(task: str, **kwargs: object) -> np.ndarray:
    env = gym.make(task, render_mode="rgb_array", width=240, height=200, **kwargs)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    return frame


def _red(frame: np.ndarray) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r > 150) & (g < 60) & (b < 60)


def test_rgb_array_frames_show_the_target_and_differ_between_tasks() -> None:
    plain, maze = _frame("TiltedPushing-v0"), _frame("TiltedPushingMaze-v0")
    assert plain.shape == (200, 240, 3) and plain.std() > 10
    assert _red(plain).sum() > 50 and _red(maze).sum() > 50  # the red target zone is in view
    # The holes are dark pits: the Maze frame has many more near-black pixels than the plain table.
    dark = lambda f: int((f.max(axis=-1) < 50).sum())  # noqa: E731
    assert dark(maze) > dark(plain) + 500
    # The target lies uphill (+y), which the default camera puts in the upper half of the image.
    rows = np.nonzero(_red(plain))[0]
    assert rows.mean() < plain.shape[0] / 2


def test_frames_follow_the_tilt() -> None:
    tilted, flat = _frame("TiltedPushing-v0"), _frame("TiltedPushing-v0", table_inclination=0.0)
    assert np.abs(tilted.astype(int) - flat.astype(int)).mean() > 5


def test_demo_records_a_gif_and_a_png(tmp_path: Path) -> None:
    gif, png = tmp_path / "demo.gif", tmp_path / "snap.png"
    args = ["--env", "TiltedPushingMaze-v0", "--policy", "scripted", "--width", "160", "--height", "120"]
    assert demo.main([*args, "--record", str(gif), "--snapshot", str(png)]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == 31 and im.size == (160, 120)
    with Image.open(png) as im:
        assert im.size == (160, 120)


def test_demo_cli_rejects_unknown_task() -> None:
    out = subprocess.run([sys.executable, "-m", "tilted_envs.demo", "--env", "Nope-v0"], capture_output=True, text=True)
    assert out.returncode == 2 and "'Nope-v0' is not registered" in out.stderr


HUMAN_EPISODE = """
import gymnasium as gym, tilted_envs
env = gym.make("TiltedPushing-v0", render_mode="human")
env.reset(seed=0)
for _ in range(3):
    env.step(env.action_space.sample())
print(type(env.unwrapped.mujoco_renderer.viewer).__name__)
env.close()
"""


@pytest.fixture
def display() -> Iterator[str]:
    """An X display: the session's own, or a virtual one from Xvfb (CI installs it)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if shutil.which("Xvfb") is None:
        pytest.skip("human rendering needs a display or Xvfb")
    number = 90 + os.getpid() % 100
    server = subprocess.Popen(["Xvfb", f":{number}", "-screen", "0", "640x480x24"], stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    try:
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_human_mode_opens_the_viewer(display: str) -> None:
    env = {**os.environ, "DISPLAY": display, "MUJOCO_GL": "glfw"}
    out = subprocess.run(
        [sys.executable, "-c", HUMAN_EPISODE], env=env, capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == "WindowViewer"


def _headless() -> dict[str, str]:
    """This process's environment without a display, rendering offscreen through EGL."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return {**env, "MUJOCO_GL": "egl"}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is for X11 / Wayland")
def test_human_mode_without_a_display_warns_once_and_opens_no_viewer() -> None:
    out = subprocess.run(
        [sys.executable, "-c", HUMAN_EPISODE], env=_headless(), capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]  # neither a C abort (-6) of the viewer nor an exception
    assert out.stdout.strip() == "NoneType"  # reset and three steps rendered, and no viewer was made
    assert out.stderr.count("render_mode='human' needs a display") == 1 and "MUJOCO_GL=egl" in out.stderr


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is for X11 / Wayland")
def test_demo_with_human_but_no_display_is_a_usage_error() -> None:
    command = [sys.executable, "-m", "tilted_envs.demo", "--env", "TiltedPushing-v0", "--human"]
    out = subprocess.run(command, env=_headless(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "--human needs a display" in out.stderr, out.stderr[-2000:]


CHECK_ENV = """
import sys, gymnasium as gym, tilted_envs
from gymnasium.utils.env_checker import check_env
env = gym.make(sys.argv[1])
check_env(env.unwrapped)  # the default arguments: every declared render mode, "human" included
env.close()
print("passed")
"""


# In a process of its own: a viewer opened without a display aborts the process, which would take pytest with it.
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is for X11 / Wayland")
@pytest.mark.parametrize("task", ["TiltedPushing-v0", "TiltedPushing-v1", "TiltedPushingMaze-v1"])
def test_check_env_with_its_default_arguments_passes_headless(task: str) -> None:
    out = subprocess.run(
        [sys.executable, "-c", CHECK_ENV, task], env=_headless(), capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0 and out.stdout.strip() == "passed", out.stderr[-3000:]
