"""Checkpoints: safe to load (tensors and plain values only), compact (an 8-bit plan cache, the cache's states
kept once) and exact (a loaded agent continues as the saved one)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import pytest
import torch

from ai_agent import Agent
from ai_agent.episodes import run_episode
from ai_agent.loop import RunConfig, run
from ai_agent.planning.cem import PlanCache

from .test_agent import small_config
from .toy_env import ENV_ID


class _Payload:
    """Unpickling this creates ``marker``: the stand-in for code a crafted checkpoint would run."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return open, (str(self.marker), "w")


def test_a_crafted_agent_file_is_refused_and_runs_nothing(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    torch.save({"format": 2, "config": {}, "payload": _Payload(marker)}, tmp_path / "agent.pt")
    with pytest.raises(ValueError, match=r"agent.pt is not an agent checkpoint .* unpickling them could run code"):
        Agent.load(tmp_path / "agent.pt")
    assert not marker.exists()


def test_a_crafted_run_state_is_refused_on_resume_and_runs_nothing(tmp_path: Path) -> None:
    run(RunConfig(ENV_ID, episodes=2, out=tmp_path, eval_every=5, eval_episodes=1), small_config())
    marker = tmp_path / "ran"
    torch.save({"rows": [], "episode": 0, "payload": _Payload(marker)}, tmp_path / "checkpoint" / "runner.pt")
    with pytest.raises(ValueError, match=r"runner.pt is not a run's checkpoint .* could run code"):
        run(RunConfig(ENV_ID, episodes=3, out=tmp_path, eval_every=5, eval_episodes=1), small_config())
    assert not marker.exists()


def test_an_agent_file_of_another_format_gets_a_clear_error(tmp_path: Path) -> None:
    env = gym.make(ENV_ID)
    Agent(env.observation_space, env.action_space, small_config()).save(tmp_path / "agent.pt")
    state = torch.load(tmp_path / "agent.pt", weights_only=True)
    torch.save({**state, "format": 1}, tmp_path / "old.pt")
    with pytest.raises(ValueError, match=r"old.pt is not an agent checkpoint of format 2 \(found format 1\)"):
        Agent.load(tmp_path / "old.pt")


def test_the_8_bit_cache_rounds_plans_to_its_steps_and_restores_exactly() -> None:
    cache = PlanCache(8, 2, 3, 1, torch.device("cpu"), dtype="uint8")
    generator = torch.Generator().manual_seed(0)
    means, stds = torch.rand(5, 3, 1, generator=generator) * 2 - 1, torch.rand(5, 3, 1, generator=generator)
    for k in range(5):
        cache.add(torch.tensor([float(k), 0.0]), means[k], stds[k])
    got_mean, got_std = cache.nearest(torch.tensor([2.1, 0.0]), 1)
    assert float((got_mean[0] - means[2]).abs().max()) <= 1 / 255 + 1e-6  # half a step of 2/255
    assert float((got_std[0] - stds[2]).abs().max()) <= 0.5 / 255 + 1e-6
    assert cache.means.dtype == torch.uint8 and cache.means.element_size() == 1
    other = PlanCache(8, 2, 3, 1, torch.device("cpu"), dtype="uint8")
    other.load_state_dict(cache.state_dict())
    for a, b in zip(
        cache.nearest(torch.tensor([3.9, 0.0]), 2), other.nearest(torch.tensor([3.9, 0.0]), 2), strict=True
    ):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    with pytest.raises(ValueError, match=r"planner\.cache_dtype must be one of float32, uint8, got .int4."):
        PlanCache(8, 2, 3, 1, torch.device("cpu"), dtype="int4")


@pytest.mark.parametrize("dtype", ["float32", "uint8"])
def test_a_saved_agent_keeps_the_cache_states_once_and_continues_identically(tmp_path: Path, dtype: str) -> None:
    env = gym.make(ENV_ID)
    config = small_config(intrinsic=True)
    config.planner.cache_dtype = dtype  # type: ignore[assignment]
    agent = Agent(env.observation_space, env.action_space, config)
    for episode in range(3):
        run_episode(env, agent, episode)
    state = agent.state_dict()
    assert state["cache"]["states"] is None  # the planned observations, which the buffer holds already
    agent.save(tmp_path / "agent.pt")
    clone = Agent.load(tmp_path / "agent.pt")
    assert clone.planner.cache is not None and agent.planner.cache is not None
    torch.testing.assert_close(clone.planner.cache.states, agent.planner.cache.states, rtol=0, atol=0)
    for k in range(2):  # a training episode and an evaluation, step for step
        a, b = (run_episode(env, x, 10 + k, evaluation=k == 1) for x in (agent, clone))
        assert a[:3] == b[:3]
    # A cache whose states are not the planned observations (here: one added by hand) keeps them in the file.
    agent.planner.cache.add(
        torch.ones(2), torch.zeros(config.planner.horizon, 1), torch.zeros(config.planner.horizon, 1)
    )
    assert agent.state_dict()["cache"]["states"] is not None


def test_the_8_bit_cache_quarters_the_cache_in_a_checkpoint(tmp_path: Path) -> None:
    env = gym.make(ENV_ID)
    sizes = {}
    for dtype in ("float32", "uint8"):
        config = small_config(intrinsic=False)
        config.planner.cache_dtype = dtype  # type: ignore[assignment]
        agent = Agent(env.observation_space, env.action_space, config)
        for episode in range(3):
            run_episode(env, agent, episode)
        cache = agent.state_dict()["cache"]
        sizes[dtype] = sum(t.numel() * t.element_size() for t in (cache["means"], cache["stds"]))
    assert sizes["uint8"] * 4 == sizes["float32"]


@pytest.mark.parametrize("replay_episodes", [0, 2])
def test_a_published_agent_evaluates_as_the_full_one_and_refuses_to_train(tmp_path: Path, replay_episodes: int) -> None:
    env = gym.make(ENV_ID)
    config = small_config(intrinsic=True)
    config.planner.replay_episodes = replay_episodes  # evaluations replay the best stored episodes
    agent = Agent(env.observation_space, env.action_space, config)
    for episode in range(4):
        run_episode(env, agent, episode)
    agent.save(tmp_path / "agent.pt")
    agent.save_policy(tmp_path / "policy.pt")
    full, published = Agent.load(tmp_path / "agent.pt"), Agent.load(tmp_path / "policy.pt")
    assert published.policy_only and not full.policy_only
    # What only training needs is not in the file: the optimizer, the training generators, the buffer
    # (but the episodes that evaluations replay).
    state = torch.load(tmp_path / "policy.pt", weights_only=True)
    assert not {"optimizer", "torch_rng", "diagnostics_rng", "numpy_rng"} & set(state)
    assert len(published.buffer) == min(replay_episodes, 4)
    assert (tmp_path / "policy.pt").stat().st_size < (tmp_path / "agent.pt").stat().st_size
    for seed in (20, 21):  # evaluation episodes, step for step: the same returns and the same last plan
        a, b = (run_episode(env, x, seed, evaluation=True) for x in (full, published))
        assert a[:3] == b[:3]
        assert full.last_plan is not None and published.last_plan is not None
        torch.testing.assert_close(full.last_plan, published.last_plan, rtol=0, atol=0)
    observation = env.reset(seed=0)[0]
    assert published.predict(observation)[0].shape == env.action_space.shape
    for call in (
        lambda: published.act(observation),
        lambda: published.observe(observation, env.action_space.sample(), 0.0, observation),
        lambda: published.end_episode(),
    ):
        with pytest.raises(ValueError, match=r"loaded from a published agent .* evaluates only"):
            call()
