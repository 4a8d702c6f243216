"""SeededResets: reset k uses seed + k, and a seed the caller passes is honoured, never dropped."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

import tilted_envs
from baselines.agents.seeding import SeededResets

gym.register_envs(tilted_envs)
TASK = "TiltedPushing-v0"


def _first_observation(seed: int) -> np.ndarray:
    observation, _ = gym.make(TASK).reset(seed=seed)
    return observation


def test_resets_count_up_from_the_seed_and_a_passed_seed_restarts_the_count() -> None:
    env = SeededResets(gym.make(TASK), seed=7)
    assert np.array_equal(env.reset()[0], _first_observation(7))
    assert np.array_equal(env.reset()[0], _first_observation(8))
    # The caller's seed is this reset's, and the next resets follow it.
    assert np.array_equal(env.reset(seed=123)[0], _first_observation(123))
    assert (env.base_seed, env.resets) == (123, 1)
    assert np.array_equal(env.reset()[0], _first_observation(124))


def test_sb3_s_seeded_first_reset_gives_the_sequence_of_the_model_s_seed() -> None:
    vec_env = DummyVecEnv([lambda: SeededResets(gym.make(TASK), seed=3)])
    vec_env.seed(3)  # what SAC(seed=3) does: the seed is passed at the next reset only
    first = vec_env.reset()
    second = vec_env.reset()
    assert np.array_equal(first[0], _first_observation(3)) and np.array_equal(second[0], _first_observation(4))
