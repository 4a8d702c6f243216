"""Registration, spaces, constructor arguments and their errors."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from tilted_envs import TableLayout, TiltedPushingEnv, layouts

from .conftest import TASKS


@pytest.mark.parametrize("task", TASKS)
def test_make_after_import(task: str) -> None:
    env = gym.make(task)
    assert env.spec is not None and env.spec.max_episode_steps == 30
    assert env.observation_space.shape == (10,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (3,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert env.unwrapped.dt == pytest.approx(0.25)
    assert env.metadata["render_fps"] == 4
    env.close()


def test_make_with_module_prefix_without_import() -> None:
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('tilted_envs:TiltedPushingMaze-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs.shape, 'trapped' in info)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(10,) True"


@pytest.mark.parametrize("task", TASKS)
def test_rotation_off_gives_8d_observation_and_2d_action(task: str) -> None:
    env = gym.make(task, finger_rotation=False)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8,) and env.action_space.shape == (2,)
    obs, *_ = env.step(np.zeros(2))
    assert obs.shape == (8,)


def test_initial_observation_matches_the_original_layout() -> None:
    env = gym.make("TiltedPushing-v0")
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        bx = info["ball_position"][0]
        assert -0.1 <= bx <= 0.1 and info["ball_position"][1] == pytest.approx(-0.15)
        # ball x / 0.23, ball y / 0.265, zero velocities and angle, finger (x / 0.15, -0.18 / 0.185).
        expected = [bx / 0.23, -0.15 / 0.265, 0, 0, 0, 0, bx / 0.15, -0.18 / 0.185, 0, 0]
        np.testing.assert_allclose(obs, expected, atol=1e-6)


def test_maze_layout_is_the_original() -> None:
    maze = layouts.maze_layout()
    assert len(maze.holes) == 5
    hole1 = maze.holes[0]
    assert (hole1.x0, hole1.x1, hole1.y0, hole1.y1) == pytest.approx((-0.0575, 0.0575, 0.0795, 0.1325))
    # The original's surface boxes (docs/environment.md): six of them.
    got = sorted((round(r.x0, 4), round(r.x1, 4), round(r.y0, 4), round(r.y1, 4)) for r in maze.surface)
    want = sorted(
        [
            (-0.23, 0.23, -0.265, -0.053),
            (-0.046, 0.046, -0.053, 0.0),
            (-0.138, 0.138, 0.0, 0.0795),
            (-0.138, -0.0575, 0.0795, 0.1325),
            (0.0575, 0.138, 0.0795, 0.1325),
            (-0.138, 0.138, 0.1325, 0.265),
        ]
    )
    assert got == want
    assert maze.target == layouts.Rect(-0.04, 0.04, 0.135, 0.185)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"layout": "spiral"}, "layout='spiral' is not known"),
        ({"ball_mass": -1.0}, "ball_mass must be a positive number"),
        ({"physics_dt": 0.003}, "must be a whole multiple"),
        ({"finger_limits": (0.3, 0.1)}, "finger_limits must be"),
        ({"max_yaw": 1.0}, "max_yaw must lie in"),
        ({"table_inclination": 2.0}, "table_inclination must lie in"),
        ({"ball_friction": float("nan")}, "ball_friction must be a non-negative number"),
        ({"no_such_arg": 1}, "unexpected arguments"),
    ],
)
def test_bad_arguments_get_clear_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises((ValueError, TypeError), match=message):
        TiltedPushingEnv(**kwargs)  # type: ignore[arg-type]


def test_bad_layouts_get_clear_errors() -> None:
    with pytest.raises(ValueError, match="overlap"):
        TableLayout(holes=(layouts.Rect(0, 0.1, 0, 0.1), layouts.Rect(0.05, 0.15, 0.05, 0.15)))
    with pytest.raises(ValueError, match="outside the accessible area"):
        TableLayout(holes=(layouts.Rect(0.2, 0.3, 0, 0.1),))


def test_bad_actions_and_reset_options_get_clear_errors() -> None:
    env = gym.make("TiltedPushing-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(3,\)"):
        env.step(np.zeros(2))
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match=r"action must be finite, got \[0\.0, (nan|inf), 0\.0\]"):
            env.step(np.array([0.0, bad, 0.0]))
    # Nothing was stepped: the env goes on as if the bad actions were never sent.
    _, reward, *_ = env.step(np.zeros(3))
    assert np.isfinite(reward)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"ball": (0, 0)})
    with pytest.raises(ValueError, match="ball_position"):
        env.reset(options={"ball_position": (0.5, 0.0)})


def test_an_id_registered_by_someone_else_is_a_conflict_not_skipped() -> None:
    code = (
        "import gymnasium as gym\n"
        "gym.register('TiltedPushing-v0', entry_point='gymnasium.envs.classic_control:PendulumEnv')\n"
        "try:\n"
        "    import tilted_envs\n"
        "except gym.error.RegistrationError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "'TiltedPushing-v0' is already registered with entry point 'gymnasium.envs.classic_control:PendulumEnv'" in (
        out.stdout
    ), out.stderr
    # The same registrations again (the module reloaded) are no conflict.
    reload = "import importlib, tilted_envs\nimportlib.reload(tilted_envs)\nprint('ok')\n"
    assert subprocess.run([sys.executable, "-c", reload], capture_output=True, text=True).stdout.strip() == "ok"
