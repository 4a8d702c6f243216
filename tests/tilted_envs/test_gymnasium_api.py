"""Gymnasium citizenship: check_env, determinism, pickling, reward, info and episode end."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, env_render_passive_checker

from tilted_envs import TiltedPushingEnv

from .conftest import TASKS, make_unwrapped


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("rotation", [True, False])
def test_check_env_passes_without_warnings(task: str, rotation: bool) -> None:
    env = gym.make(task, finger_rotation=rotation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # "human" warns without a display (test_rendering runs check_env's defaults headless, in a process of
        # its own); the offscreen modes are checked below and in test_rendering.
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("task", TASKS)
def test_render_check_for_rgb_array(task: str) -> None:
    env = gym.make(task, render_mode="rgb_array", width=160, height=120)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)
        env_render_passive_checker(env.unwrapped)
        frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    env.close()


def _rollout(task: str, seed: int, steps: int = 60, **kwargs: object) -> list[np.ndarray]:
    env = gym.make(task, **kwargs)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        out += [obs, np.array([reward]), info["ball_position"]]
        if terminated or truncated:
            out.append(env.reset()[0])
    return out


@pytest.mark.parametrize("task", TASKS)
def test_seeded_runs_are_bit_for_bit_reproducible(task: str) -> None:
    a, b = _rollout(task, seed=3), _rollout(task, seed=3)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.tobytes() == y.tobytes()
    c = _rollout(task, seed=4)
    assert any(x.tobytes() != y.tobytes() for x, y in zip(a, c, strict=True))


@pytest.mark.parametrize("task", TASKS)
def test_env_pickles(task: str) -> None:
    env = gym.make(task, finger_rotation=False).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert isinstance(clone, TiltedPushingEnv) and clone.finger_rotation is False
    o1, _ = env.reset(seed=1)
    o2, _ = clone.reset(seed=1)
    np.testing.assert_array_equal(o1, o2)


def test_episode_is_truncated_at_30_steps_never_terminated() -> None:
    env = gym.make("TiltedPushingMaze-v0")
    env.reset(seed=0)
    for t in range(30):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (t == 29)
        assert set(info) == {"is_success", "ball_position", "trapped"}
        assert isinstance(info["is_success"], bool) and isinstance(info["trapped"], bool)
    assert "trapped" not in gym.make("TiltedPushing-v0").reset(seed=0)[1]


def test_reward_is_the_originals() -> None:
    env = make_unwrapped("TiltedPushing-v0")
    env.reset(seed=0)
    for a in ([0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [2.0, 0.0, 0.0]):
        _, reward, *_ = env.step(np.array(a))
        # The action term uses the action as passed, before clipping (as the original did).
        assert reward == pytest.approx(0.001 * (1 - np.sum(np.square(a)) / 3))
    # A ball resting on the finger inside the target zone earns 1 + the action term.
    env.reset(seed=0, options={"ball_position": (0.0, 0.16), "finger_position": (0.0, 0.135)})
    _, reward, _, _, info = env.step(np.zeros(3))
    assert info["is_success"] and reward == pytest.approx(1.001)
    two_d = make_unwrapped("TiltedPushing-v0", finger_rotation=False)
    two_d.reset(seed=0)
    _, reward, *_ = two_d.step(np.array([1.0, 0.0]))
    assert reward == pytest.approx(0.001 * 0.5)


def test_terminate_when_trapped() -> None:
    env = gym.make("TiltedPushingMaze-v0", terminate_when_trapped=True)
    env.reset(seed=0, options={"ball_position": (0.0, 0.1)})  # in the central hole
    _, _, terminated, truncated, info = env.step(np.zeros(3))
    assert info["trapped"] and terminated and not truncated
    env = gym.make("TiltedPushingMaze-v0")
    env.reset(seed=0, options={"ball_position": (0.0, 0.1)})
    _, _, terminated, _, info = env.step(np.zeros(3))
    assert info["trapped"] and not terminated


@pytest.mark.parametrize("task", TASKS)
def test_observations_stay_inside_the_declared_space(task: str) -> None:
    env = gym.make(task)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    for _ in range(600):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs), obs
        if terminated or truncated:
            obs, _ = env.reset()
