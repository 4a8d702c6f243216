"""Physics validated against what the original (PyBullet) does, as docs/environment.md records it."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from tilted_envs import TiltedPushingEnv

from .conftest import TASKS, make_unwrapped

G_SLOPE = (5.0 / 7.0) * 9.81 * math.sin(0.2)  # rolling-sphere acceleration on the 0.2 rad slope


def original_deceleration(v: np.ndarray) -> np.ndarray:
    """The original's free-roll acceleration at speed v (docs/environment.md)."""
    return G_SLOPE - 0.04 * v - 0.60 * v**2


def _substeps(env: TiltedPushingEnv, seconds: float) -> int:
    return round(seconds / env.model.opt.timestep)


def test_free_ball_rolls_like_the_originals() -> None:
    env = make_unwrapped("TiltedPushing-v0")
    assert G_SLOPE == pytest.approx(1.392, abs=1e-3)
    env.reset(seed=0, options={"ball_position": (0.0, 0.24), "finger_position": (0.14, -0.18)})
    dt = env.model.opt.timestep
    speeds, ys = [], []
    while env.ball_position_3d()[1] > -0.21:
        mujoco.mj_step(env.model, env.data)
        speeds.append(-env.ball_velocity_3d()[1])
        ys.append(env.ball_position_3d()[1])
    v = np.array(speeds)
    a = np.gradient(v, dt)
    assert v.max() >= 0.95  # the test covers speeds up to ~1 m/s
    rel = np.abs(a - original_deceleration(v)) / original_deceleration(v)
    assert rel[2:-2].max() < 0.10, f"worst relative error {rel[2:-2].max():.3f}"
    # Starts at the rolling-sphere acceleration (after 10 ms of contact settling).
    assert a[2:6].mean() == pytest.approx(G_SLOPE, rel=0.02)
    # Rolling, not sliding: the contact point is at rest (v = omega * r).
    omega = env.data.qvel[env._ball_qvel + 3 : env._ball_qvel + 6]
    assert np.linalg.norm(omega) * env.ball_radius == pytest.approx(v[-1], rel=0.02)


def test_free_roll_positions_after_each_step_match_the_original() -> None:
    env = make_unwrapped("TiltedPushing-v0")
    env.reset(seed=0, options={"ball_position": (0.0, 0.20), "finger_position": (0.14, -0.18)})
    ys = []
    for _ in range(3):
        env.step(np.zeros(3))
        ys.append(env.ball_position_3d()[1])
    np.testing.assert_allclose(ys, [0.156, 0.031, -0.164], atol=0.005)


@pytest.mark.parametrize(
    ("action", "velocity"),
    [
        ((1.0, 0.0, 0.0), (0.15, 0.0, 0.0)),
        ((0.0, -1.0, 0.0), (0.0, -0.15, 0.0)),
        ((1.0, 1.0, 0.0), (0.15, 0.15, 0.0)),  # the speed is the norm: 0.212 m/s
        ((-0.4, 0.7, 0.2), (-0.06, 0.105, 0.6)),
        ((0.0, 0.0, -0.3), (0.0, 0.0, -0.9)),
    ],
)
def test_finger_tracks_the_commanded_velocity(action: tuple[float, ...], velocity: tuple[float, ...]) -> None:
    env = make_unwrapped("TiltedPushing-v0")
    env.reset(seed=0, options={"ball_position": (0.0, 0.2), "finger_position": (0.0, 0.0)})
    target = np.array(velocity)
    env.data.ctrl[:] = 0
    env.step(np.array(action))
    _, v_end = env.finger_state()
    np.testing.assert_allclose(v_end, target, atol=0.05 * np.abs(target).max())
    # Within the step: reached within 10 ms and then held within 5 %.
    env.reset(seed=0, options={"ball_position": (0.0, 0.2), "finger_position": (0.0, 0.0)})
    env.data.ctrl[:] = target
    worst = 0.0
    for k in range(_substeps(env, 0.25)):
        mujoco.mj_step(env.model, env.data)
        if (k + 1) * env.model.opt.timestep >= 0.010:
            _, v = env.finger_state()
            worst = max(worst, float(np.max(np.abs(v - target)) / np.abs(target).max()))
    assert worst < 0.05


def test_finger_stops_at_its_workspace_limits() -> None:
    env = make_unwrapped("TiltedPushing-v0")
    env.reset(seed=0, options={"ball_position": (-0.2, 0.2), "finger_position": (0.1, 0.1)})
    for _ in range(8):
        env.step(np.array([1.0, 1.0, 1.0]))
        q, _ = env.finger_state()
        assert np.all(q <= np.array([0.15, 0.185, 0.3]) + np.array([1e-3, 1e-3, 5e-3])), q
    np.testing.assert_allclose(q, [0.15, 0.185, 0.3], atol=2e-3)
    # Along a wall the other axis still moves: the finger slides along the side.
    env.step(np.array([1.0, -1.0, 0.0]))
    q2, _ = env.finger_state()
    assert q2[0] == pytest.approx(0.15, abs=2e-3) and q2[1] == pytest.approx(0.185 - 0.0375, abs=2e-3)


def _ball_to_finger_distance(env: TiltedPushingEnv) -> float:
    """Distance from the ball centre to the finger box, in the table plane (the box spans the ball's height)."""
    b = env.ball_position_3d()
    q, _ = env.finger_state()
    yaw = q[2] if env.finger_rotation else 0.0
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = b[0] - q[0], b[1] - q[1]
    local = np.array([c * dx + s * dy, -s * dx + c * dy])
    half = np.array(env.finger_size[:2]) / 2
    return float(np.linalg.norm(np.maximum(np.abs(local) - half, 0.0)))


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_ten_thousand_random_steps_stay_physical(task: str) -> None:
    env = make_unwrapped(task)
    env.action_space.seed(1)
    env.reset(seed=1)
    hx, hy = env.layout.accessible_half_extents
    r = env.ball_radius
    bottom = r - env.layout.hole_depth if env.layout.holes else r
    for step in range(10_000):
        if step % 30 == 0:
            env.reset()
        obs, reward, *_ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        b = env.ball_position_3d()
        # Never leaves the table, never passes through a barrier (1 mm of contact softness allowed).
        assert abs(b[0]) <= hx - r + 1e-3 and abs(b[1]) <= hy - r + 1e-3, b
        assert bottom - 1e-3 <= b[2] <= r + 2e-3, b
        # Never passes through the finger, whose bottom is above the ball's centre while the ball is on top.
        if b[2] > env.finger_height - r:
            assert _ball_to_finger_distance(env) >= r - 2e-3
        q, _ = env.finger_state()
        assert np.all(np.abs(q) <= np.array([0.15, 0.185, 0.3]) + np.array([1e-3, 1e-3, 5e-3])), q
    assert all(w.number == 0 for w in env.data.warning), [w.number for w in env.data.warning]


@pytest.mark.parametrize("hole", range(5))
def test_a_ball_in_a_hole_stays_trapped(hole: int) -> None:
    env = make_unwrapped("TiltedPushingMaze-v0")
    rect = env.layout.holes[hole]
    cx, cy = rect.center
    env.reset(seed=hole, options={"ball_position": (cx, cy), "finger_position": (float(np.clip(cx, -0.15, 0.15)), 0.0)})
    env.action_space.seed(hole)
    # Holes 2+3 and 4+5 touch and form L-shaped pits: the ball may roll from one part into the other.
    pit = {hole} | {j for j, other in enumerate(env.layout.holes) if _touch(rect, other)}
    for _ in range(300):
        _, _, _, _, info = env.step(env.action_space.sample())
        assert info["trapped"]
        assert env.layout.hole_index(*info["ball_position"]) in pit


def _touch(a: object, b: object) -> bool:
    ax0, ax1, ay0, ay1 = a.x0, a.x1, a.y0, a.y1  # type: ignore[attr-defined]
    bx0, bx1, by0, by1 = b.x0, b.x1, b.y0, b.y1  # type: ignore[attr-defined]
    return ax0 <= bx1 and bx0 <= ax1 and ay0 <= by1 and by0 <= ay1


def _ball_on_face(env: TiltedPushingEnv, x_offset: float = 0.0, yaw: float = 0.0) -> None:
    """Reset with the ball resting on the finger's uphill face and the finger turned to ``yaw``."""
    env.reset(seed=0, options={"ball_position": (x_offset, -0.05), "finger_position": (0.0, -0.075)})
    steps = 2
    for _ in range(steps):
        env.step(np.array([0.0, 0.0, (yaw / steps) / (3.0 * 0.25)]))


def test_flat_face_pushes_the_ball_up_the_slope() -> None:
    env = make_unwrapped("TiltedPushing-v0")
    _ball_on_face(env)
    b0 = env.ball_position_3d().copy()
    for _ in range(4):
        env.step(np.array([0.0, 0.6, 0.0]))  # 0.09 m/s up
        q, _ = env.finger_state()
        b = env.ball_position_3d()
        assert b[1] - q[1] == pytest.approx(0.025, abs=0.002)  # resting on the face
        assert abs(b[0] - b0[0]) < 0.002
    assert b[1] - b0[1] == pytest.approx(4 * 0.25 * 0.09, abs=0.003)


def test_flat_face_does_not_carry_the_ball_sideways() -> None:
    env = make_unwrapped("TiltedPushing-v0")
    _ball_on_face(env)
    b0 = env.ball_position_3d().copy()
    q0, _ = env.finger_state()
    for _ in range(2):
        env.step(np.array([0.1 / 0.15, 0.0, 0.0]))
    b, (q, _) = env.ball_position_3d(), env.finger_state()
    # The plate slides out from under the ball: it follows far less than the finger and falls off.
    assert abs(b[0] - b0[0]) < 0.4 * abs(q[0] - q0[0])
    assert b[1] < q[1]


@pytest.mark.parametrize("yaw", [0.3, -0.3])
def test_yawed_face_moves_the_ball_sideways(yaw: float) -> None:
    env = make_unwrapped("TiltedPushing-v0")
    _ball_on_face(env, yaw=yaw)
    b0 = env.ball_position_3d().copy()
    env.step(np.array([0.0, 0.5, 0.0]))
    dx = env.ball_position_3d()[0] - b0[0]
    # The face's normal is (-sin yaw, cos yaw): the ball rolls toward -sign(yaw) x.
    assert -np.sign(yaw) * dx > 0.01


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_corner_pushes_the_ball_sideways(side: float) -> None:
    env = make_unwrapped("TiltedPushing-v0", finger_rotation=False)
    env.reset(seed=0, options={"ball_position": (side * 0.013, -0.05), "finger_position": (0.0, -0.08)})
    b0 = env.ball_position_3d().copy()
    env.step(np.array([0.0, 0.5]))
    env.step(np.array([0.0, 0.5]))
    assert side * (env.ball_position_3d()[0] - b0[0]) > 0.01


def _ball_after_episode(task: str, offset: float, push: float) -> tuple[float, float]:
    """Ball (x, y) after 30 steps of a constant push from a ball resting ``offset`` m off the face's centre."""
    env = make_unwrapped(task)
    env.reset(seed=1, options={"ball_position": (offset, -0.15), "finger_position": (0.0, -0.18)})
    for _ in range(30):
        env.step(np.array([0.0, push, 0.0]))
    x, y = env.ball_position_3d()[:2]
    return float(x), float(y)


@pytest.mark.parametrize("push", [0.0, 1.0])
def test_v0_finger_turns_under_an_off_centre_ball_and_drops_it(push: float) -> None:
    # v0's yaw servo yields to the ball's weight; the turned face rolls the ball further out until it falls.
    assert _ball_after_episode("TiltedPushing-v0", 0.0, push)[1] > -0.16  # centred: held or carried up
    assert _ball_after_episode("TiltedPushing-v0", 0.002, push)[1] < -0.22  # 2 mm off: at the bottom wall


@pytest.mark.parametrize("offset", [0.002, 0.005, 0.008])
def test_v1_finger_holds_an_off_centre_ball_like_the_original(offset: float) -> None:
    # The original's arm does not yield: a ball anywhere on the 2 cm face stays there, held or pushed.
    x, y = _ball_after_episode("TiltedPushing-v1", offset, 0.0)
    assert y == pytest.approx(-0.155, abs=0.003) and x == pytest.approx(offset, abs=0.001)
    x, y = _ball_after_episode("TiltedPushing-v1", offset, 1.0)
    assert y > 0.2 and x == pytest.approx(offset, abs=0.001)  # carried to the top, through the target zone


def test_v1_finger_yaws_like_v0() -> None:
    yaws = []
    for task in ("TiltedPushing-v0", "TiltedPushing-v1"):
        env = make_unwrapped(task)
        env.reset(seed=1)
        env.step(np.array([0.0, 0.0, 0.2]))  # 0.6 rad/s for 0.25 s
        yaws.append(env.finger_state()[0][2])
    assert yaws[0] == pytest.approx(0.15, rel=0.02)
    assert yaws[1] == pytest.approx(yaws[0], rel=0.01)
