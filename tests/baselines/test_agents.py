"""The SAC wrapper: SB3's own training, episode boundaries, seeds and bit-exact save / load."""

from __future__ import annotations

import dataclasses
import gc
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import SAC, HerReplayBuffer
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import tilted_envs  # noqa: F401
from baselines.agents.mpc import MPCLearner
from baselines.agents.sac import SACLearner, SeededResets
from baselines.config import HERConfig, SACConfig, agent_config, make_bench_config

TASK = "TiltedPushing-v0"
SMALL = SACConfig(learning_starts=30, buffer_size=1_000, batch_size=16, net_arch=(16, 16))
SMALL_HER = HERConfig(learning_starts=30, buffer_size=1_000, batch_size=16, net_arch=(16, 16))


def _params(model: SAC) -> list[torch.Tensor]:
    return [p.detach().clone() for p in model.policy.parameters()]


def test_episode_wise_training_equals_one_long_sb3_learn() -> None:
    learner = SACLearner(TASK, SMALL, seed=3, total_steps=1_000)
    results = [learner.train_episode(3 + e) for e in range(3)]
    assert [r.steps for r in results] == [30, 30, 30]
    assert all(len(r.infos) == 30 and "ball_position" in r.infos[0] for r in results)

    env = DummyVecEnv([lambda: SeededResets(Monitor(gym.make(TASK)), 3)])
    reference = SAC(
        "MlpPolicy", env, learning_starts=30, buffer_size=1_000, batch_size=16,
        policy_kwargs={"net_arch": [16, 16]}, seed=3, device="cpu",
    )  # fmt: skip
    reference.learn(total_timesteps=90)
    assert reference.num_timesteps == learner.model.num_timesteps == 90
    assert reference._n_updates == learner.model._n_updates == 60
    for a, b in zip(_params(reference), _params(learner.model), strict=True):
        assert torch.equal(a, b)


@pytest.mark.parametrize("her", [False, True], ids=["sac", "sac-her"])
def test_save_and_load_continue_bit_for_bit(tmp_path: Path, her: bool) -> None:
    config = SMALL_HER if her else SMALL
    straight = SACLearner(TASK, config, seed=1, total_steps=1_000)
    expected = [straight.train_episode(1 + e).ret for e in range(4)]

    first = SACLearner(TASK, config, seed=1, total_steps=1_000)
    got = [first.train_episode(1 + e).ret for e in range(2)]
    first.save(tmp_path)
    torch.manual_seed(999)  # whatever happens between the kill and the restart
    np.random.seed(999)
    second = SACLearner(TASK, config, seed=1, total_steps=1_000)
    second.load(tmp_path)
    assert isinstance(second.model.replay_buffer, HerReplayBuffer) == her
    got += [second.train_episode(1 + e).ret for e in range(2, 4)]
    assert got == expected
    for a, b in zip(_params(straight.model), _params(second.model), strict=True):
        assert torch.equal(a, b)


def test_a_budget_raised_after_the_buffer_filled_goes_on_as_a_longer_run(tmp_path: Path) -> None:
    # One learner after the other: SB3 draws from the process-global generators, which SAC(seed=...) reseeds.
    straight = SACLearner(TASK, SMALL, seed=4, total_steps=120)
    expected = [straight.train_episode(4 + e).ret for e in range(4)]
    # The buffer is sized to the run (min(buffer_size, steps)): a 2-episode run fills its 60 exactly.
    short = SACLearner(TASK, SMALL, seed=4, total_steps=60)
    for e in range(2):
        short.train_episode(4 + e)
    assert short.model.replay_buffer.full and short.model.replay_buffer.pos == 0
    short.save(tmp_path)
    longer = SACLearner(TASK, SMALL, seed=4, total_steps=120)
    longer.load(tmp_path)
    assert not longer.model.replay_buffer.full and longer.model.replay_buffer.pos == 60
    assert [longer.train_episode(4 + e).ret for e in range(2, 4)] == expected[2:]


def test_the_published_policy_acts_as_the_trained_agent_and_cannot_resume(tmp_path: Path) -> None:
    learner = SACLearner(TASK, SMALL, seed=5, total_steps=1_000)
    for e in range(2):
        learner.train_episode(5 + e)
    learner.save_policy(tmp_path)
    assert (tmp_path / "sac.pt").stat().st_size < 100_000  # the actor alone (16 x 16 here)
    published = SACLearner(TASK, SMALL, seed=0, total_steps=1_000)
    published.load(tmp_path, replay_buffer=False)
    assert published.evaluate(123).ret == learner.evaluate(123).ret
    with pytest.raises(ValueError, match=r"holds the policy alone .* cannot resume"):
        SACLearner(TASK, SMALL, seed=0, total_steps=1_000).load(tmp_path)


def test_deterministic_evaluation_does_not_disturb_training() -> None:
    # One learner after the other: SB3 draws from the process-global generators, which SAC(seed=...) reseeds.
    a = SACLearner(TASK, SMALL, seed=2, total_steps=1_000)
    a.train_episode(2)
    expected = a.train_episode(3).ret
    b = SACLearner(TASK, SMALL, seed=2, total_steps=1_000)
    b.train_episode(2)
    evaluation = b.evaluate(1_000_000)
    assert evaluation.steps == 30 and len(evaluation.infos) == 30
    assert b.train_episode(3).ret == expected


def test_mpc_trainer_records_positions_and_renders() -> None:
    # Three random episodes and up to 90 gradient steps: enough for the model to have learned something.
    config = make_bench_config("smoke", ["agent.random_episodes=3", "agent.training.max_steps=90"])
    learner = MPCLearner(TASK, agent_config(config, "ai", 0), render_size=64)
    result = learner.train_episode(0)
    assert result.steps == 30 and len(result.infos) == 30
    assert np.asarray(result.infos[0]["ball_position"]).shape == (2,)
    for seed in (1, 2):
        learner.train_episode(seed)
    planned = learner.train_episode(3)  # the model fitted to episodes 0-2 predicts episode 3 before training on it
    # The ball errors in metres, against the error of predicting that the ball stays where it is (from the
    # recorded positions, in metres, over one step and over the planning horizon). Measured at seed 0: one step
    # 0.010 m (the ball moves 0.019 m a step), horizon 0.025 m (0.071 m); untrained networks in the same
    # place got 0.96 and 0.95 of the ball's own motion, and reading the errors in normalized units instead of
    # metres multiplies them by ~4 (the half-extents are 0.23 and 0.265 m). A 0.46 x 0.53 m table bounds
    # neither well: the ball moves about 2 cm a step.
    ball = np.array([info["ball_position"] for info in planned.infos])
    h = learner.agent.config.planner.horizon
    still_1 = float(np.sqrt(np.mean(np.sum((ball[1:] - ball[:-1]) ** 2, axis=1))))
    still_h = float(np.sqrt(np.mean(np.sum((ball[h:] - ball[:-h]) ** 2, axis=1))))
    assert 0 < planned.stats["model_error_1step_m"] < 0.7 * still_1, (planned.stats, still_1)
    assert 0 < planned.stats["model_error_horizon_m"] < 0.7 * still_h, (planned.stats, still_h)
    shown = learner.evaluate(5, render=True)
    assert len(shown.frames) == 30 and shown.frames[0].shape == (64, 64, 3)
    assert shown.stats["planning_hz"] > 0


def test_sac_her_trains_on_goals_relabels_and_measures_the_real_target() -> None:
    learner = SACLearner(TASK, SMALL_HER, seed=4, total_steps=1_000)
    assert isinstance(learner.model.replay_buffer, HerReplayBuffer)
    assert learner.vec_env.envs[0].unwrapped.goal == "table"
    results = [learner.train_episode(4 + e) for e in range(3)]
    assert [r.steps for r in results] == [30, 30, 30] and learner.model._n_updates == 60
    # The return is the task's (no success: the action term alone, at most 0.001 per step), not the goal's.
    assert all(0 < r.ret <= 0.03 for r in results)
    # HER's relabelled samples carry the reward of the goal they were given: some must be reached.
    buffer = learner.model.replay_buffer
    samples = buffer.sample(2_000)
    rewards = samples.rewards.numpy().ravel()
    assert (rewards >= 1).any() and (rewards < 1).any()
    goals = samples.observations["desired_goal"].numpy()
    assert len(np.unique(goals.round(6), axis=0)) > 3, "relabelled goals are the states the ball reached"
    evaluation = learner.evaluate(1_000_000)
    assert evaluation.steps == 30 and not evaluation.success
    assert np.array_equal(learner.env.unwrapped.desired_goal, learner.env.unwrapped.layout.target_center)


def test_sac_her_reports_the_task_return_which_is_the_goal_return_for_the_target_goal() -> None:
    learner = SACLearner(TASK, dataclasses.replace(SMALL_HER, goal="target"), seed=5, total_steps=1_000)
    results = [learner.train_episode(5 + e) for e in range(2)]
    monitor = learner._wrapper.env
    assert isinstance(monitor, Monitor)
    np.testing.assert_allclose([r.ret for r in results], monitor.get_episode_rewards(), rtol=1e-6)


def test_one_learn_call_pauses_between_episodes_and_its_thread_ends_with_the_learner() -> None:
    learner = SACLearner(TASK, SMALL, seed=6, total_steps=1_000)
    learner.train_episode(6)
    thread = learner._thread
    assert thread is not None and thread.is_alive()
    steps = learner.model.num_timesteps
    time.sleep(0.2)  # paused: learn does not go on between episodes
    assert learner.model.num_timesteps == steps == 30
    learner.train_episode(7)
    assert learner._thread is thread  # the same learn call, not a new one per episode
    learner.close()
    assert not thread.is_alive()
    dropped = SACLearner(TASK, SMALL, seed=6, total_steps=1_000)
    dropped.train_episode(6)
    thread = dropped._thread
    assert thread is not None
    del dropped
    gc.collect()
    thread.join(timeout=10)
    assert not thread.is_alive()


def test_an_error_inside_learn_reaches_the_runner_and_the_budget_is_kept() -> None:
    learner = SACLearner(TASK, SMALL, seed=7, total_steps=60)

    def fail(info: dict[str, Any]) -> None:
        if info["ball_position"] is not None:
            raise KeyError("from the step callback")

    with pytest.raises(KeyError, match="from the step callback"):
        learner.train_episode(7, on_step=fail)
    learner.close()
    short = SACLearner(TASK, SMALL, seed=7, total_steps=60)
    short.train_episode(7)
    short.train_episode(8)
    with pytest.raises(RuntimeError, match="trained the 60 steps it was built for"):
        short.train_episode(9)
    short.close()


def test_sac_checkpoints_as_often_in_training_progress_as_the_mpc_agents() -> None:
    from baselines.runner import _checkpoint_every

    long = make_bench_config("long")  # checkpoint_every 5, SAC trains 3x the episodes
    assert [_checkpoint_every(long, a) for a in ("ai", "non-intrinsic", "sac", "sac-her")] == [5, 5, 15, 15]
    assert _checkpoint_every(make_bench_config("default"), "sac") == 10  # every episode of the MPC agents, x10
