"""The goal-conditioned tasks: Gymnasium-Robotics' conventions, and a reward that is the base task's."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tilted_envs
from tilted_envs import GOAL_TASKS, TiltedPushingGoalEnv

PAIRS = list(GOAL_TASKS.items())


@pytest.mark.parametrize("goal", ["target", "table"])
@pytest.mark.parametrize("task", list(GOAL_TASKS.values()))
def test_check_env_passes_for_gymnasium_and_sb3(task: str, goal: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(task, goal=goal)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    # SB3's checker also compares compute_reward with the step's reward on its own random rollouts.
    sb3_check_env(env.unwrapped, warn=False)
    env.close()


@pytest.mark.parametrize(("task", "goal_task"), PAIRS)
def test_target_goal_env_is_the_base_task_step_for_step(task: str, goal_task: str) -> None:
    base, goal = gym.make(task), gym.make(goal_task)
    obs, info = base.reset(seed=3)
    gobs, ginfo = goal.reset(seed=3)
    np.testing.assert_array_equal(gobs["observation"], obs)
    np.testing.assert_array_equal(gobs["desired_goal"], base.unwrapped.layout.target_center)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1.2, 1.2, size=3)
        obs, reward, terminated, truncated, info = base.step(action)
        gobs, greward, gterminated, gtruncated, ginfo = goal.step(action)
        np.testing.assert_array_equal(gobs["observation"], obs)
        np.testing.assert_array_equal(gobs["achieved_goal"], info["ball_position"])
        assert greward == reward  # exactly, not approximately
        assert (gterminated, gtruncated) == (terminated, truncated)
        assert ginfo["in_target"] == ginfo["is_success"] == info["is_success"]


@pytest.mark.parametrize("goal_task", list(GOAL_TASKS.values()))
def test_compute_reward_equals_the_step_reward_on_many_states(goal_task: str) -> None:
    env = gym.make(goal_task)
    inner = env.unwrapped
    assert isinstance(inner, TiltedPushingGoalEnv)
    rng = np.random.default_rng(1)
    hx, hy = inner.layout.accessible_half_extents
    target = inner.layout.target
    achieved, desired, infos, rewards = [], [], [], []
    for k in range(240):
        # Half the balls start in or around the target zone, so that both rewards occur often.
        if k % 2:
            ball = rng.uniform((target.x0 - 0.02, target.y0 - 0.01), (target.x1 + 0.02, target.y1 + 0.03))
        else:
            ball = rng.uniform((-hx + 0.02, -hy + 0.02), (hx - 0.02, hy - 0.02))
        env.reset(seed=k, options={"ball_position": ball})
        obs, reward, *_, info = env.step(rng.uniform(-1, 1, size=3))
        assert reward == inner.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
        infos.append(info)
        rewards.append(reward)
    rewards_array = np.array(rewards)
    assert {0, 1} <= set(np.floor(rewards_array).tolist()), "the states must include the target and elsewhere"
    # Batched, with a sequence of infos (SB3's HerReplayBuffer passes an array of dicts) ...
    batched = inner.compute_reward(np.array(achieved), np.array(desired), np.array(infos, dtype=object))
    np.testing.assert_array_equal(batched, rewards_array)
    # ... and without the action term, the sparse part alone.
    sparse = inner.compute_reward(np.array(achieved), np.array(desired), [{} for _ in infos])
    np.testing.assert_array_equal(sparse, [float(i["in_target"]) for i in infos])


def test_compute_reward_decides_the_zone_edges_as_the_env_does() -> None:
    env = gym.make("TiltedPushingGoal-v0").unwrapped
    t = env.layout.target
    xs = np.array([t.x0, np.nextafter(t.x0, -1), t.x1, np.nextafter(t.x1, 1), 0.5 * (t.x0 + t.x1)])
    ys = np.array([t.y0, np.nextafter(t.y0, -1), t.y1, np.nextafter(t.y1, 1), 0.5 * (t.y0 + t.y1)])
    points = np.array([(x, y) for x in xs for y in ys])
    rewards = env.compute_reward(points, np.broadcast_to(env.layout.target_center, points.shape), None)
    np.testing.assert_array_equal(rewards, [float(t.contains(x, y)) for x, y in points])


def test_table_goals_are_seeded_on_the_table_and_outside_the_holes() -> None:
    env = gym.make("TiltedPushingMazeGoal-v0", goal="table")
    inner = env.unwrapped
    goals = np.array([env.reset(seed=s)[0]["desired_goal"] for s in range(300)])
    again = np.array([env.reset(seed=s)[0]["desired_goal"] for s in range(300)])
    np.testing.assert_array_equal(goals, again)
    hx, hy = inner.layout.accessible_half_extents
    r = inner.ball_radius
    assert np.all(np.abs(goals[:, 0]) <= hx - r) and np.all(np.abs(goals[:, 1]) <= hy - r)
    assert all(inner.layout.hole_index(x, y) < 0 for x, y in goals)
    # Spread over the table, not a point: both halves of each axis are drawn.
    assert (goals[:, 0] < 0).any() and (goals[:, 0] > 0).any() and (goals[:, 1] > 0.1).any()


def test_success_is_the_goal_and_in_target_is_the_task() -> None:
    env = gym.make("TiltedPushingGoal-v0", goal="table")
    obs, info = env.reset(seed=0)
    ball = obs["achieved_goal"]
    obs, info = env.reset(seed=0, options={"desired_goal": ball})
    np.testing.assert_array_equal(obs["desired_goal"], ball)
    assert info["is_success"] and not info["in_target"]
    target = env.unwrapped.layout.target_center
    obs, info = env.reset(seed=0, options={"ball_position": target, "desired_goal": target})
    assert info["is_success"] and info["in_target"]


def test_bad_goal_arguments_are_refused_with_what_is_allowed() -> None:
    with pytest.raises(ValueError, match=r"goal='middle'.*'target', 'table'"):
        gym.make("TiltedPushingGoal-v0", goal="middle")
    env = gym.make("TiltedPushingGoal-v0").unwrapped
    with pytest.raises(ValueError, match="same shape"):
        env.compute_reward(np.zeros((4, 2)), np.zeros((3, 2)), None)
    with pytest.raises(ValueError, match="3 dicts for 4 goal pairs"):
        env.compute_reward(np.zeros((4, 2)), np.zeros((4, 2)), [{}, {}, {}])
    with pytest.raises(ValueError, match="desired_goal"):
        env.reset(seed=0, options={"desired_goal": (5.0, 0.0)})


def test_pickling_keeps_the_goal_distribution() -> None:
    env = tilted_envs.TiltedPushingGoalEnv(goal="table", layout="maze")
    copy = pickle.loads(pickle.dumps(env))
    assert isinstance(copy, TiltedPushingGoalEnv) and copy.goal == "table" and copy.layout.holes
    a, _ = env.reset(seed=5)
    b, _ = copy.reset(seed=5)
    np.testing.assert_array_equal(a["desired_goal"], b["desired_goal"])
