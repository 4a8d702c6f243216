"""Consecutive evaluation actions of the agent: each plan warm-starts from the last, until ``reset``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ai_agent import Agent, make_config

from .test_agent import SMALL


def test_after_reset_the_same_observation_and_seed_give_the_same_action() -> None:
    config = make_config("fast", SMALL)
    assert config.planner.warm_start  # the fast preset's: the next plan starts from the last one, shifted
    box = gym.spaces.Box(-1.0, 1.0, (2,))
    agent = Agent(box, gym.spaces.Box(-1.0, 1.0, (1,)), config)
    obs = np.array([0.3, -0.2], dtype=np.float32)

    def planned(reset: bool, seed: int = 5) -> np.ndarray:
        if reset:
            agent.reset()
        agent.evaluation_generator.manual_seed(seed)
        return agent.act(obs, evaluation=True)

    first = planned(reset=False)  # a fresh agent has no plan to start from
    warm = planned(reset=False)  # the same draws, from the first plan
    assert not np.array_equal(first, warm)
    assert np.array_equal(planned(reset=True), first) and np.array_equal(planned(reset=True), first)
    agent.reset()
    agent.evaluation_generator.manual_seed(5)
    action, _ = agent.predict(obs)  # SB3's interface plans the same way
    assert np.array_equal(action, first)
