"""The goal-conditioned form of the tilted tasks (TiltedPushingGoal-v0, TiltedPushingMazeGoal-v0).

The Gymnasium-Robotics convention (the Fetch tasks), so that Hindsight Experience Replay works unchanged:
a ``Dict`` observation and a vectorized ``compute_reward(achieved_goal, desired_goal, info)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces, utils
from numpy.typing import NDArray

from tilted_envs.tilted_pushing import TiltedPushingEnv

__all__ = ["GOAL_DISTRIBUTIONS", "TiltedPushingGoalEnv"]

GOAL_DISTRIBUTIONS = ("target", "table")


class TiltedPushingGoalEnv(TiltedPushingEnv):
    r"""
    ## Description
    `TiltedPushingEnv` with a goal: the same physics, actions, episode length and reward, but the
    observation names what is to be achieved, as in Gymnasium-Robotics' Fetch tasks. The *goal* is a
    zone of the target's size (0.08 x 0.05 m) centred on `desired_goal`; the task's own target is the goal
    centred at the target zone's centre (0, 0.16).

    ## Observation Space
    `Dict` with three entries:

    | Key             | Space                               | Content |
    |-----------------|-------------------------------------|---------|
    | `observation`   | `Box(float32, (10,))` (8 w/o rotation) | the observation of `TiltedPushingEnv`, unchanged |
    | `achieved_goal` | `Box(float64, (2,))`                | the ball centre (x, y), table frame, metres |
    | `desired_goal`  | `Box(float64, (2,))`                | the centre of the goal zone, table frame, metres |

    The goals are float64 so that `compute_reward` decides the zone's edges exactly as the env does.

    ## Goals
    `goal="target"` (the default, and what the registered ids use): `desired_goal` is always the target
    zone's centre, so this env's reward is the base task's reward, step for step.
    `goal="table"`: at each reset `desired_goal` is drawn uniformly (from `self.np_random`) over the
    accessible area, at least a ball radius from the barriers and outside every hole. This is the
    multi-goal setting HER was designed for (Andrychowicz et al. 2017: multi-goal training learned
    Fetch pushing faster than a single goal): the policy practises pushing the ball to many places, the
    frontier of where it can push it moves outward, and a policy conditioned on the real target can be
    evaluated on an env made with `goal="target"`. `reset(options={"desired_goal": (x, y)})` sets it.

    ## Rewards
    `reward = compute_reward(achieved_goal, desired_goal, info)
            = 1[|achieved_goal - desired_goal| <= target_extents / 2 on both axes] + info["action_reward"]`,
    with `info["action_reward"] = action_weight * (1 - |a|^2 / n)`, the dense action term of the base task.
    For the target goal this is exactly the base task's reward (the zone test is the same arithmetic).
    `compute_reward` accepts one goal pair or a batch (leading dimensions) and `info` as a dict, a sequence
    of dicts (one per goal pair), or dicts without `action_reward` (then the action term is 0: SB3's
    `HerReplayBuffer` passes empty dicts unless `copy_info_dict=True`, so its relabelled rewards omit the
    action term, at most 0.001 per step).

    ## Info
    The base task's entries, and `is_success`: the ball lies in the *goal* zone (Gymnasium-Robotics'
    meaning, logged by SB3); `in_target`: the ball lies in the task's target zone (the base task's
    `is_success`), whatever the goal; `action_reward`.

    ## Arguments
    `goal` ("target" or "table"), and every argument of `TiltedPushingEnv`.
    """

    def __init__(self, goal: str = "target", **kwargs: Any) -> None:
        if goal not in GOAL_DISTRIBUTIONS:
            raise ValueError(f"goal={goal!r} is not known; allowed: {', '.join(map(repr, GOAL_DISTRIBUTIONS))}")
        super().__init__(**kwargs)
        # After the base class, which records its own arguments positionally: pickling must rebuild this class.
        utils.EzPickle.__init__(self, goal=goal, **kwargs)
        self.goal = goal
        self._target_center = np.array(self.layout.target_center, dtype=np.float64)
        self._goal_half = 0.5 * np.array(self.layout.target_extents, dtype=np.float64)
        hx, hy = self.layout.accessible_half_extents
        bound = np.array([hx, hy], dtype=np.float64)
        base_space = self.observation_space
        self.observation_space = spaces.Dict(
            {
                "observation": base_space,
                "achieved_goal": spaces.Box(-bound, bound, dtype=np.float64),
                "desired_goal": spaces.Box(-bound, bound, dtype=np.float64),
            }
        )
        self._desired_goal = self._target_center.copy()

    # ------------------------------------------------------------------ Gymnasium API
    # The goal-conditioned observation is a dict (Gymnasium-Robotics' convention), not the base task's array.
    def step(  # type: ignore[override]
        self, action: NDArray[np.floating]
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        observation, _, terminated, truncated, info = super().step(action)
        info = self._goal_info(info, action)
        achieved = info["ball_position"].astype(np.float64)
        reward = float(self.compute_reward(achieved, self._desired_goal, info))
        return self._goal_observation(observation, achieved), reward, terminated, truncated, info

    def reset(  # type: ignore[override]  # a dict observation, as in step
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        options = dict(options or {})
        requested = options.pop("desired_goal", None)
        observation, info = super().reset(seed=seed, options=options or None)
        if requested is not None:
            self._desired_goal = self._checked_point(
                requested, "desired_goal", self.layout.accessible_half_extents, 0.0
            ).astype(np.float64)
        elif self.goal == "table":
            self._desired_goal = self._sample_goal()
        else:
            self._desired_goal = self._target_center.copy()
        info = self._goal_info(info, None)
        achieved = info["ball_position"].astype(np.float64)
        return self._goal_observation(observation, achieved), info

    def compute_reward(
        self,
        achieved_goal: NDArray[np.floating],
        desired_goal: NDArray[np.floating],
        info: Mapping[str, Any] | Sequence[Mapping[str, Any]] | NDArray[Any] | None,
    ) -> NDArray[np.float64] | float:
        """The reward of reaching ``achieved_goal`` when ``desired_goal`` was asked, for one pair or a batch."""
        achieved = np.asarray(achieved_goal, dtype=np.float64)
        desired = np.asarray(desired_goal, dtype=np.float64)
        if achieved.shape != desired.shape or achieved.shape[-1:] != (2,):
            raise ValueError(
                f"achieved_goal and desired_goal must have the same shape (..., 2), got {achieved.shape} "
                f"and {desired.shape}"
            )
        # Written as the base task's zone test (x0 <= x <= x1 with x0 = centre - extent / 2), so that the
        # target goal decides points on the edges exactly as the env does.
        inside = np.all((desired - self._goal_half <= achieved) & (achieved <= desired + self._goal_half), axis=-1)
        reward = inside.astype(np.float64) + _action_rewards(info, inside.shape)
        return float(reward) if reward.ndim == 0 else reward

    # ------------------------------------------------------------------ helpers
    @property
    def desired_goal(self) -> NDArray[np.float64]:
        """The goal of the current episode (table frame, metres)."""
        return self._desired_goal.copy()

    def _sample_goal(self) -> NDArray[np.float64]:
        hx, hy = self.layout.accessible_half_extents
        low = np.array([-hx, -hy]) + self.ball_radius
        high = np.array([hx, hy]) - self.ball_radius
        while True:  # the holes cover a small part of the table: a few draws at most
            goal = self.np_random.uniform(low, high)
            if self.layout.hole_index(*goal) < 0:
                return goal.astype(np.float64)

    def _goal_info(self, info: dict[str, Any], action: NDArray[np.floating] | None) -> dict[str, Any]:
        info = dict(info)
        ball = np.asarray(info["ball_position"], dtype=np.float64)
        info["in_target"] = info["is_success"]
        info["is_success"] = bool(self.compute_reward(ball, self._desired_goal, None) == 1.0)
        info["action_reward"] = 0.0 if action is None else self.action_reward(action)
        return info

    def _goal_observation(self, observation: NDArray[np.float32], achieved: NDArray[np.float64]) -> dict[str, Any]:
        return {"observation": observation, "achieved_goal": achieved, "desired_goal": self._desired_goal.copy()}


def _action_rewards(info: Any, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """The ``action_reward`` entries of one info dict or of a batch of them (0 where absent)."""
    if info is None:
        return np.zeros(shape)
    if isinstance(info, Mapping):
        return np.full(shape, float(info.get("action_reward", 0.0)))
    values = np.array([float(i.get("action_reward", 0.0)) for i in np.ravel(np.asarray(info, dtype=object))])
    if values.size != int(np.prod(shape)):
        raise ValueError(f"info holds {values.size} dicts for {int(np.prod(shape))} goal pairs")
    return values.reshape(shape)
