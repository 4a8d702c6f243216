"""The agent's small parts on their own: the action scaler, the episode recorder, the choice of the best
episodes, the members' mean rollouts and the evaluation recorder every learner shares."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from ai_agent.actions import ActionScaler
from ai_agent.config import ModelConfig
from ai_agent.episodes import recording_steps
from ai_agent.imagination import Imagination
from ai_agent.models import EnsembleDynamics
from ai_agent.training import Episode, EpisodeRecorder, ReplayBuffer


def test_the_action_scaler_maps_the_unit_box_onto_the_bounds_and_back() -> None:
    scaler = ActionScaler(torch.tensor([-2.0, 0.0]), torch.tensor([2.0, 10.0]))
    scaled = torch.tensor([[-1.0, -1.0], [0.0, 0.5], [1.0, 1.0]])
    env = scaler.to_env(scaled)
    torch.testing.assert_close(env, torch.tensor([[-2.0, 0.0], [0.0, 7.5], [2.0, 10.0]]))
    torch.testing.assert_close(scaler.from_env(env), scaled)


def test_the_episode_recorder_keeps_one_first_observation_and_starts_empty_again() -> None:
    recorder = EpisodeRecorder()
    with pytest.raises(RuntimeError, match="without any observe"):
        recorder.finish()
    for t in range(3):
        recorder.add(np.full(2, t), np.full(1, t), float(t), np.full(2, t + 1))
    episode = recorder.finish()
    assert episode.observations[:, 0].tolist() == [0, 1, 2, 3] and episode.rewards.tolist() == [0, 1, 2]
    assert episode.rewards.dtype == np.float32 and len(recorder) == 0


def test_the_best_episodes_are_the_highest_returns_the_earlier_first_on_ties() -> None:
    buffer = ReplayBuffer()
    for value in (1.0, 3.0, 1.0, 2.0):
        buffer.add(Episode(np.zeros((3, 1), np.float32), np.zeros((2, 1), np.float32), np.full(2, value, np.float32)))
    assert buffer.highest_returns(3) == [1, 3, 0]
    assert buffer.highest_returns(10) == [1, 3, 0, 2]


def test_the_member_means_follow_each_member_s_own_mean_prediction() -> None:
    torch.manual_seed(0)
    dynamics = EnsembleDynamics(2, 1, ModelConfig(members=3, dynamics_hidden=(8,), reward_hidden=(4,)))
    imagination = Imagination(dynamics, ActionScaler(torch.tensor([-1.0]), torch.tensor([1.0])))
    starts, actions = torch.randn(4, 2), torch.rand(4, 5, 1) * 2 - 1
    means = imagination.member_means(starts, actions)
    assert means.shape == (3, 4, 6, 2)
    torch.testing.assert_close(means[:, :, 0], starts.expand(3, -1, -1))
    step = dynamics.clip_state(dynamics.predict(means[:, :, 2], actions[:, 2].unsqueeze(0))[0])
    torch.testing.assert_close(means[:, :, 3], step)
    assert not torch.equal(means[0], means[1])  # each member its own trajectory
    # A plan from one state is the same rollout, in raw units.
    plan = imagination.plan(starts[1], actions[1])
    np.testing.assert_allclose(plan, imagination.raw(means[:, 1]).numpy())


class _FrameEnv:
    def __init__(self) -> None:
        self.renders = 0

    def render(self) -> np.ndarray:
        self.renders += 1
        return np.full((2, 2, 3), self.renders, dtype=np.uint8)


def test_recording_steps_keeps_infos_and_frames_in_order_and_calls_both_hooks() -> None:
    env = _FrameEnv()
    seen: list[int] = []
    before: list[int] = []
    step, infos, frames = recording_steps(
        env,  # type: ignore[arg-type]
        render=True,
        on_step=lambda info: seen.append(info["t"]),
        before_frame=lambda so_far: before.append(len(so_far)),
    )
    for t in range(3):
        step({"t": t})
    assert [i["t"] for i in infos] == [0, 1, 2] and seen == [0, 1, 2]
    assert before == [1, 2, 3]  # the hook sees the step's own info before its frame is taken
    assert [int(f[0, 0, 0]) for f in frames] == [1, 2, 3]
    quiet: dict[str, Any] = {}
    step, infos, frames = recording_steps(env, render=False)  # type: ignore[arg-type]
    step(quiet)
    assert infos == [quiet] and frames == [] and env.renders == 3
