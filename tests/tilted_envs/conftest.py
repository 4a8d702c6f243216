from __future__ import annotations

import os

import pytest

# Headless rendering through EGL, also when pytest is run without the Makefile.
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym

import tilted_envs

TASKS = ["TiltedPushing-v0", "TiltedPushingMaze-v0", "TiltedPushing-v1", "TiltedPushingMaze-v1"]


@pytest.fixture(params=TASKS)
def task(request: pytest.FixtureRequest) -> str:
    return request.param


def make_unwrapped(task: str, **kwargs: object) -> tilted_envs.TiltedPushingEnv:
    env = gym.make(task, **kwargs).unwrapped
    assert isinstance(env, tilted_envs.TiltedPushingEnv)
    return env
