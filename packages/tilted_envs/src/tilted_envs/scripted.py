"""Model-free scripted controllers that read only the observation.

They exist to show that the tasks are solvable at 4 Hz by control alone (the difficulty for learning
agents is exploration), to check the physics against the original's measured behaviour, and to make
demo animations. They are not agents: they know the task's geometry.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from tilted_envs.tilted_pushing import TiltedPushingEnv

__all__ = ["ScriptedPusher", "WaypointPusher", "success_rate"]


class ScriptedPusher:
    """Carry the ball up the slope on the finger's face and steer it toward a target x.

    Each step: yaw the face toward the target line (rotation on), so the ball rolls along the face toward
    it; move the finger sideways to stay under the ball (proportional on the ball-finger offset, with a
    velocity lead); climb at ``climb_speed`` until the ball is at ``goal_y``, then hold. Without rotation
    it pushes straight up under the ball; with ``corner_offset`` > 0 it tries to ride the ball on the
    finger's corner instead (the finger stays that far to the far side of the ball, so the corner pushes
    the ball toward the target line) — measured to do worse than the straight push here, see the README.

    Args:
        env: the (unwrapped) environment, for the observation scales and the action layout.
        goal: (x, y) in the table frame where the ball should end up (default: the target centre).
        climb_speed: finger speed up the slope while carrying (m/s).
    """

    def __init__(
        self,
        env: TiltedPushingEnv,
        goal: Sequence[float] | NDArray[np.floating] | None = None,
        climb_speed: float = 0.08,
        yaw_gain: float = 5.0,
        yaw_damping: float = 3.0,
        lateral_gain: float = 1.0,
        velocity_lead: float = 0.25,
        corner_offset: float = 0.0,
    ) -> None:
        self.env = env
        self.goal = np.asarray(env.layout.target_center if goal is None else goal, dtype=np.float64)
        self.climb_speed = climb_speed
        self.yaw_gain = yaw_gain
        self.yaw_damping = yaw_damping
        self.lateral_gain = lateral_gain
        self.velocity_lead = velocity_lead
        self.corner_offset = corner_offset
        hx, hy = env.layout.accessible_half_extents
        self._ball_scale = np.array([hx, hy])
        self._finger_scale = np.array(env.finger_limits)
        self._rotation = env.finger_rotation
        # Where the fingertip sits when the ball rests on its uphill face.
        self._contact_dy = 0.5 * env.finger_size[1] + env.ball_radius

    def decode(self, obs: NDArray[np.floating]) -> dict[str, NDArray[np.float64] | float]:
        """The observation in table-frame units (m, m/s, rad)."""
        o = np.asarray(obs, dtype=np.float64)
        env = self.env
        out: dict[str, NDArray[np.float64] | float] = {
            "ball": o[0:2] * self._ball_scale,
            "ball_velocity": o[2:4] * env.ball_velocity_scale,
        }
        k = 4
        if self._rotation:
            out["yaw"] = float(o[4] * env.max_yaw)
            out["yaw_rate"] = float(o[5] * env.max_yaw_rate)
            k = 6
        out["finger"] = o[k : k + 2] * self._finger_scale
        out["finger_velocity"] = o[k + 2 : k + 4] * env.max_speed
        return out

    def __call__(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        env, s = self.env, self.decode(obs)
        ball, ball_v, finger = s["ball"], s["ball_velocity"], s["finger"]
        assert isinstance(ball, np.ndarray) and isinstance(ball_v, np.ndarray) and isinstance(finger, np.ndarray)
        dt = env.control_dt
        error_x = float(self.goal[0] - ball[0])
        # Predicted ball x at the end of the step: the finger aims there.
        ball_x = ball[0] + self.velocity_lead * ball_v[0]
        if self._rotation:
            offset = 0.0
            # Face normal (-sin yaw, cos yaw): a positive yaw pushes the ball toward -x.
            # PD on the ball's x: steer toward the goal line, damped by the ball's sideways velocity.
            steer = self.yaw_gain * error_x - self.yaw_damping * float(ball_v[0])
            yaw_target = float(np.clip(-steer, -1.0, 1.0)) * env.max_yaw
            yaw = float(s["yaw"])
        else:
            # Ride the ball on the corner on the far side from the goal line.
            offset = -np.sign(error_x) * self.corner_offset if abs(error_x) > 0.005 else 0.0
        vx = self.lateral_gain * (ball_x + offset - finger[0]) / dt
        # Climb while the ball is below the goal; hold it there once it arrived.
        finger_goal_y = self.goal[1] - self._contact_dy
        vy = float(np.clip((finger_goal_y - finger[1]) / dt, -self.climb_speed, self.climb_speed))
        if ball[1] - finger[1] < 0.0:  # the ball is below the finger: it fell off, stop pushing
            vy = 0.0
        action = [vx / env.max_speed, vy / env.max_speed]
        if self._rotation:
            action.append((yaw_target - yaw) / (env.max_yaw_rate * dt))
        return np.clip(np.array(action, dtype=np.float32), -1.0, 1.0)


class WaypointPusher:
    """Carry the ball through a list of waypoints (table frame, m) with a :class:`ScriptedPusher`.

    The ball is steered toward the x of the current waypoint while climbing to its y; the next waypoint
    takes over once the ball is within ``tolerance`` of the current one's y. The default path leads
    through the Maze: up the central gap between the lower holes, then around the central hole on its
    left, then into the target.
    """

    MAZE_PATH: tuple[tuple[float, float], ...] = ((0.0, -0.03), (-0.095, 0.06), (-0.095, 0.14), (0.0, 0.16))

    def __init__(
        self,
        env: TiltedPushingEnv,
        waypoints: Sequence[Sequence[float]] | None = None,
        tolerance: float = 0.01,
        **pusher_kwargs: float,
    ) -> None:
        self.env = env
        self.waypoints = [np.asarray(w, dtype=np.float64) for w in (waypoints or self.MAZE_PATH)]
        self.tolerance = tolerance
        self.pusher = ScriptedPusher(env, goal=self.waypoints[0], **pusher_kwargs)
        self._index = 0

    def reset(self) -> None:
        self._index = 0
        self.pusher.goal = self.waypoints[0]

    def __call__(self, obs: NDArray[np.floating]) -> NDArray[np.float32]:
        ball = self.pusher.decode(obs)["ball"]
        assert isinstance(ball, np.ndarray)
        while self._index < len(self.waypoints) - 1 and ball[1] >= self.waypoints[self._index][1] - self.tolerance:
            self._index += 1
        self.pusher.goal = self.waypoints[self._index]
        return self.pusher(obs)


def success_rate(
    env: gym.Env, controller: ScriptedPusher | WaypointPusher, episodes: int = 100, seed: int = 0
) -> tuple[float, list[int]]:
    """Fraction of seeded episodes (seeds ``seed, seed + 1, ...``) with the ball in the target at least
    once, and the first successful step of each successful one."""
    successes, first_steps = 0, []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        if isinstance(controller, WaypointPusher):
            controller.reset()
        for t in range(10_000):
            obs, _, terminated, truncated, info = env.step(controller(obs))
            if info["is_success"]:
                successes += 1
                first_steps.append(t)
                break
            if terminated or truncated:
                break
    return successes / episodes, first_steps
