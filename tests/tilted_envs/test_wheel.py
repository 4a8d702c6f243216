"""The package installs from a built wheel into a fresh venv, assets included, with no torch."""

from __future__ import annotations

import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "packages" / "tilted_envs"

EPISODE = """
import gymnasium as gym, tilted_envs, importlib.util, sys
assert "site-packages" in tilted_envs.__file__, tilted_envs.__file__
for task in ("TiltedPushing-v0", "TiltedPushingMaze-v0"):
    env = gym.make(task)
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
print("torch" if importlib.util.find_spec("torch") else "no-torch")
"""


@pytest.mark.slow
def test_wheel_installs_and_runs_outside_the_source_tree(tmp_path: Path) -> None:
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(PACKAGE)],
        check=True,
        cwd=tmp_path,
    )
    (wheel,) = wheels.glob("tilted_envs-*.whl")
    import zipfile

    names = zipfile.ZipFile(wheel).namelist()
    assert "tilted_envs/assets/tilted_table.xml" in names

    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    subprocess.run(
        [str(python), "-m", "pip", "install", "--quiet", "-c", str(ROOT / "constraints.txt"), str(wheel)],
        check=True,
        cwd=tmp_path,
    )
    out = subprocess.run([str(python), "-c", EPISODE], check=True, capture_output=True, text=True, cwd=tmp_path)
    assert out.stdout.strip() == "no-torch"
