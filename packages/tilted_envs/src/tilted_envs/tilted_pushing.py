"""The tilted-table ball-pushing task in MuJoCo (TiltedPushing-v0 and TiltedPushingMaze-v0)."""

from __future__ import annotations

import math
import os
import sys
import warnings
from importlib import resources
from string import Template
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
from numpy.typing import NDArray

from tilted_envs.layouts import TableLayout, maze_layout, plain_layout

__all__ = ["OBSERVATION_NAMES", "TiltedPushingEnv"]

_TEMPLATE = "tilted_table.xml"
_LAYOUTS = {"plain": plain_layout, "maze": maze_layout}

TABLE_HEIGHT = 0.70
"""World height (m) of the table surface's centre: the original scene's table top; only the rendering sees it."""
FINGER_MASS = 1.0
"""kg: heavy next to the 20 g ball, so contacts barely disturb the velocity-servoed finger (see ``mjcf``)."""
FINGER_YAW_INERTIA = 1e-3
"""kg m^2: the finger's default inertia about each principal axis (v0's). The yaw servo's gain is set from it
for a one-step time constant, so it is also the servo's stiffness against the ball: at 1e-3 a ball resting 2 mm
off the face's centre turns the finger enough (a tenth of a degree) to roll off within an episode."""
STIFF_FINGER_YAW_INERTIA = 0.1
"""kg m^2: the v1 tasks' finger inertia: 100 times v0's, so the yaw servo holds against the ball like the
original's arm (a ball up to 9 mm off the face's centre stays on it for a whole episode, held or pushed) and
still tracks its commanded yaw rate as v0's does (within 0.3 % after one step)."""
OBSERVATION_MARGIN = 0.02
"""Slack (normalized units) of the ball-position bounds beyond the accessible area: contacts are soft."""
FINGER_OBSERVATION_BOUND = 1.05
"""Bound of the normalized finger position and yaw: the workspace limit plus servo overshoot."""
RATE_OBSERVATION_BOUND = 1.5
"""Bound of the normalized finger velocities and yaw rate: the commanded maximum plus contact transients."""
BALL_SPEED_BOUND = 2.0
"""m/s: above a roll down the whole table plus the finger's top speed."""

OBSERVATION_NAMES = (
    "ball_x",
    "ball_y",
    "ball_vx",
    "ball_vy",
    "finger_yaw",
    "finger_yaw_rate",
    "finger_x",
    "finger_y",
    "finger_vx",
    "finger_vy",
)
"""Names of the observation's rows with rotation on (the class docstring's table); without it rows 4 and 5
(the yaw) are dropped: :attr:`TiltedPushingEnv.observation_names`."""

DEFAULT_CAMERA_CONFIG: dict[str, Any] = {
    "distance": 1.0,
    "azimuth": 125.0,
    "elevation": -38.0,
    "lookat": np.array([0.0, 0.02, 0.66]),
}


class TiltedPushingEnv(MujocoEnv, utils.EzPickle):
    r"""
    ## Description
    A finger pushes a ball up a tilted table into a target zone at the top edge. The table (0.50 x 0.57 m,
    with 0.02 x 0.03 m barriers around an accessible 0.46 x 0.53 m area) is tilted by 0.2 rad about its x
    axis, so the ball rolls back down unless the finger holds it. The finger is a 0.02 x 0.01 x 0.08 m
    box that hangs 1 cm above the surface; it moves in a plane parallel to the table and, with rotation on,
    turns about the table normal. The reward is sparse: the ball has to be carried, balanced on the
    finger, into a 0.08 x 0.05 m zone before anything is learned about it.

    This is the task of Schneider et al., "Active Inference for Robotic Manipulation" (2022), reimplemented
    from the authors' PyBullet code ("sisyphus-env"). `TiltedPushingMaze-v0` adds five holes (the original's
    layout); a ball that falls into one is trapped for good, because the finger cannot reach below the
    surface.

    All quantities are in the *table frame*: origin at the centre of the table's top surface, x across the
    table, y up the slope, z along the table normal.

    ## Action Space
    `Box(-1, 1, (3,), float32)` (`Box(-1, 1, (2,), float32)` with `finger_rotation=False`). Actions are
    clipped to [-1, 1] and scaled to velocity commands, tracked by stiff velocity servos:

    | Num | Action                           | Control Min | Control Max | Unit  |
    |-----|----------------------------------|-------------|-------------|-------|
    | 0   | finger velocity along table x    | -0.15       | 0.15        | m/s   |
    | 1   | finger velocity along table y    | -0.15       | 0.15        | m/s   |
    | 2   | finger yaw rate (rotation on)    | -3          | 3           | rad/s |

    ## Observation Space
    `Box(float32)` with 10 values (8 with `finger_rotation=False`: rows 4 and 5 are dropped), in the
    original's order and scaling (each value divided by the scale below; not clipped, so e.g. a fast ball
    gives velocities beyond 1):

    | Num | Observation                      | Scale      | Unit  |
    |-----|----------------------------------|------------|-------|
    | 0   | ball x                           | 0.23       | m     |
    | 1   | ball y                           | 0.265      | m     |
    | 2   | ball velocity x                  | 0.2        | m/s   |
    | 3   | ball velocity y                  | 0.2        | m/s   |
    | 4   | finger yaw (rotation on)         | 0.3        | rad   |
    | 5   | finger yaw rate (rotation on)    | 3          | rad/s |
    | 6   | finger x                         | 0.15       | m     |
    | 7   | finger y                         | 0.185      | m     |
    | 8   | finger velocity x                | 0.15       | m/s   |
    | 9   | finger velocity y                | 0.15       | m/s   |

    The scales are the accessible half-extents, the ball-velocity scale, the yaw range and rate, the finger
    workspace and the finger speed; they follow the constructor arguments.

    ## Rewards
    `reward = 1[ball centre in the target zone, edges included] + action_weight * (1 - |a|^2 / n)`, with `a`
    the action as passed (before clipping), `n` its dimension and `action_weight = 0.001`: exactly the
    original's reward. The target zone is 0.08 x 0.05 m, centred at (0, 0.16).

    ## Starting State
    The ball at rest at (U[-0.1, 0.1], -0.15), the finger 3 cm below it at (ball x, -0.18), yaw 0, at rest.
    No physics step runs before the first observation. `reset(options={"ball_position": (x, y),
    "finger_position": (x, y)})` places either elsewhere (table frame, metres).

    ## Episode End
    - Truncation: after 30 steps (7.5 s at 4 Hz), through `max_episode_steps` of the registration.
    - Termination: never by default. With `terminate_when_trapped=True` (Maze) the episode terminates when
      the ball falls into a hole.

    `info` carries `is_success` (ball in the target this step), `ball_position` (table frame, m), and in
    layouts with holes `trapped` (the ball lies in a hole, below the finger's reach).

    ## Arguments
    | Parameter               | Default   | Description |
    |-------------------------|-----------|-------------|
    | `layout`                | "plain"   | "plain", "maze" or a `TableLayout` (table size, barriers, holes, target) |
    | `table_inclination`     | 0.2       | tilt of the table about its x axis (rad); +y is uphill |
    | `ball_radius`           | 0.02      | m |
    | `ball_mass`             | 0.02      | kg |
    | `ball_friction`         | 0.5       | the ball's friction coefficient; pair values are products, as in Bullet |
    | `table_friction`        | 0.5       | the table's coefficient: ball-table mu = 0.5 * 0.5 = 0.25 |
    | `finger_friction`       | 1.0       | the finger's coefficient: ball-finger mu = 1.0 * 0.5 = 0.5 |
    | `ball_drag_linear`      | 0.04      | rolling drag a(v) = c1 v + c2 v^2 of the original's damping: c1 (1/s) |
    | `ball_drag_quadratic`   | 0.60      | c2 (1/m) |
    | `finger_size`           | (0.02, 0.01, 0.08) | finger box along table x, y and the normal (m) |
    | `finger_height`         | 0.01      | height of the fingertip above the surface (m) |
    | `finger_limits`         | (0.15, 0.185) | finger workspace half-extents (m) |
    | `finger_rotation`       | True      | whether the finger can yaw (3-D action, 10-D observation) |
    | `finger_mass`           | 1.0       | kg; the x/y servos' gain is mass / `physics_dt` (a one-step time constant) |
    | `finger_yaw_inertia`    | 1e-3      | kg m^2 (v1: 0.1); yaw servo gain = inertia / `physics_dt`: its stiffness |
    | `max_speed`             | 0.15      | finger speed per axis at action 1 (m/s) |
    | `max_yaw`               | 0.3       | yaw range (rad) |
    | `max_yaw_rate`          | 3.0       | yaw rate at action 1 (rad/s) |
    | `ball_velocity_scale`   | 0.2       | divisor of the ball velocity in the observation (m/s) |
    | `action_weight`         | 0.001     | weight of the action term of the reward |
    | `ball_start_x_range`    | 0.1       | ball x at reset ~ U[-r, r] (m) |
    | `ball_start_y`          | -0.15     | ball y at reset (m) |
    | `finger_start_offset`   | 0.03      | finger starts this far below the ball (m) |
    | `control_dt`            | 0.25      | control interval (s): 4 Hz |
    | `physics_dt`            | 0.002     | MuJoCo time step (s): 125 substeps per control step |
    | `terminate_when_trapped`| False     | end the episode (terminated) when the ball falls into a hole |

    ## Differences from the original (on purpose)
    - The UR10 arm and its Cartesian velocity controller are replaced by a directly driven finger (two slide
      joints and a hinge with stiff velocity servos). The original controller's bugs are not reproduced:
      its target point `clip(p + h)` bent the motion toward the border-hit point, its acceleration limit
      mixed the control and physics time steps, and its yaw correction was one-sided. Here the finger
      moves exactly in the commanded direction, at (0.15 a0, 0.15 a1) m/s, and stops at its workspace
      limits (commands that would leave the workspace within the step are reduced so that it stops there).
    - The fingertip starts at its working height of 1 cm (the original started it at 2.5 cm and needed
      4-6 steps to come down) and is held there.
    - Bullet's default ball damping (linear and angular, 0.04) becomes an equivalent speed-dependent drag on
      the ball (MuJoCo's ellipsoid fluid model), fitted so that the free roll decelerates like the original:
      a(v) = (5/7) g sin(0.2) - 0.04 v - 0.60 v^2.
    - Contacts have no torsional (spinning) friction: with the original's Bullet coefficients taken as
      MuJoCo torsional values, a flat finger face would carry the ball sideways, which the original's does
      not (docs/environment.md).
    - The observation is float32 (the original returned float64 under a float32 space); its declared bounds
      are the physical ranges, not [-1, 1].
    - Seeding follows Gymnasium (`reset(seed=...)`, all randomness from `self.np_random`); the original used
      the unseeded global NumPy RNG.

    ## Version History
    - v1: the finger's yaw servo holds against the ball (`finger_yaw_inertia=0.1`). In v0 (1e-3) the ball's
      weight on a point off the face's centre turns the finger, the turned face rolls the ball further out,
      and a ball resting 2 mm off centre falls off within an episode, held still or pushed; the original's arm
      does not yield, and a ball on its face stays put anywhere on the face. Everything else is v0's.
    - v0: initial release.
    """

    # An annotated dict, not a ClassVar: Gymnasium's Env declares metadata as an instance attribute.
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"],
        "render_fps": 4,
    }

    def __init__(
        self,
        layout: str | TableLayout = "plain",
        table_inclination: float = 0.2,
        ball_radius: float = 0.02,
        ball_mass: float = 0.02,
        ball_friction: float = 0.5,
        table_friction: float = 0.5,
        finger_friction: float = 1.0,
        ball_drag_linear: float = 0.04,
        ball_drag_quadratic: float = 0.60,
        finger_size: tuple[float, float, float] = (0.02, 0.01, 0.08),
        finger_height: float = 0.01,
        finger_limits: tuple[float, float] = (0.15, 0.185),
        finger_rotation: bool = True,
        finger_mass: float = FINGER_MASS,
        finger_yaw_inertia: float = FINGER_YAW_INERTIA,
        max_speed: float = 0.15,
        max_yaw: float = 0.3,
        max_yaw_rate: float = 3.0,
        ball_velocity_scale: float = 0.2,
        action_weight: float = 0.001,
        ball_start_x_range: float = 0.1,
        ball_start_y: float = -0.15,
        finger_start_offset: float = 0.03,
        control_dt: float = 0.25,
        physics_dt: float = 0.002,
        terminate_when_trapped: bool = False,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 480,
        camera_id: int | None = None,
        camera_name: str | None = None,
        default_camera_config: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        # Every argument, by name, so that pickling rebuilds the same env (the first statement: locals() holds
        # exactly the arguments here).
        arguments = {k: v for k, v in locals().items() if k not in ("self", "kwargs", "__class__")}
        utils.EzPickle.__init__(self, **arguments, **kwargs)
        if kwargs:
            raise TypeError(f"TiltedPushingEnv got unexpected arguments {sorted(kwargs)}")
        # As Gymnasium's MuJoCo envs, the viewer of render_mode="human" opens at the first render(), not here
        # (see render: without a display it warns instead).
        self._warned_no_display = False
        if isinstance(layout, str):
            if layout not in _LAYOUTS:
                raise ValueError(f"layout={layout!r} is not known; use one of {sorted(_LAYOUTS)} or a TableLayout")
            layout = _LAYOUTS[layout]()
        elif not isinstance(layout, TableLayout):
            raise TypeError(f"layout must be a str or a TableLayout, got {type(layout).__name__}")
        self.layout: TableLayout = layout

        for name, value in {
            "ball_radius": ball_radius,
            "ball_mass": ball_mass,
            "finger_height": finger_height,
            "finger_mass": finger_mass,
            "finger_yaw_inertia": finger_yaw_inertia,
            "max_speed": max_speed,
            "ball_velocity_scale": ball_velocity_scale,
            "control_dt": control_dt,
            "physics_dt": physics_dt,
        }.items():
            if not (isinstance(value, int | float) and value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        for name, value in {
            "ball_friction": ball_friction,
            "table_friction": table_friction,
            "finger_friction": finger_friction,
            "ball_drag_linear": ball_drag_linear,
            "ball_drag_quadratic": ball_drag_quadratic,
            "action_weight": action_weight,
            "ball_start_x_range": ball_start_x_range,
        }.items():
            if not (isinstance(value, int | float) and value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a non-negative number, got {value!r}")
        if not -0.5 * math.pi < table_inclination < 0.5 * math.pi:
            raise ValueError(f"table_inclination must lie in (-pi/2, pi/2) rad, got {table_inclination!r}")
        n_substeps = round(control_dt / physics_dt)
        if n_substeps < 1 or abs(n_substeps * physics_dt - control_dt) > 1e-9:
            raise ValueError(f"control_dt={control_dt} must be a whole multiple of physics_dt={physics_dt}")
        if len(finger_size) != 3 or min(finger_size) <= 0:
            raise ValueError(f"finger_size must be three positive lengths, got {finger_size!r}")
        hx, hy = layout.accessible_half_extents
        if len(finger_limits) != 2 or not (0 < finger_limits[0] < hx and 0 < finger_limits[1] < hy):
            raise ValueError(
                f"finger_limits must be two positive half-extents inside the accessible area ({hx}, {hy}), "
                f"got {finger_limits!r}"
            )
        if finger_rotation and not (0 < max_yaw <= math.pi / 4 and max_yaw_rate > 0):
            raise ValueError(
                f"with finger_rotation, max_yaw must lie in (0, pi/4] and max_yaw_rate be > 0, "
                f"got max_yaw={max_yaw!r}, max_yaw_rate={max_yaw_rate!r}"
            )

        self.table_inclination = float(table_inclination)
        self.ball_radius = float(ball_radius)
        self.ball_mass = float(ball_mass)
        self.ball_friction = float(ball_friction)
        self.table_friction = float(table_friction)
        self.finger_friction = float(finger_friction)
        self.ball_drag_linear = float(ball_drag_linear)
        self.ball_drag_quadratic = float(ball_drag_quadratic)
        self.finger_size = tuple(float(v) for v in finger_size)
        self.finger_height = float(finger_height)
        self.finger_limits = (float(finger_limits[0]), float(finger_limits[1]))
        self.finger_rotation = bool(finger_rotation)
        self.finger_mass = float(finger_mass)
        self.finger_yaw_inertia = float(finger_yaw_inertia)
        self.observation_names = tuple(n for n in OBSERVATION_NAMES if self.finger_rotation or "yaw" not in n)
        """The name of every observation row (``OBSERVATION_NAMES``, less the yaw rows without rotation)."""
        self.max_speed = float(max_speed)
        self.max_yaw = float(max_yaw)
        self.max_yaw_rate = float(max_yaw_rate)
        self.ball_velocity_scale = float(ball_velocity_scale)
        self.action_weight = float(action_weight)
        self.ball_start_x_range = float(ball_start_x_range)
        self.ball_start_y = float(ball_start_y)
        self.finger_start_offset = float(finger_start_offset)
        self.control_dt = float(control_dt)
        self.physics_dt = float(physics_dt)
        self.terminate_when_trapped = bool(terminate_when_trapped)
        self._table_pos = np.array([0.0, 0.0, TABLE_HEIGHT])
        c, s = math.cos(self.table_inclination), math.sin(self.table_inclination)
        # Columns are the table axes expressed in world coordinates (rotation about world x).
        self._table_rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])

        # render_fps follows the control interval (MujocoEnv asserts it against dt).
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.control_dt)}
        MujocoEnv.__init__(
            self,
            str(resources.files("tilted_envs") / "assets" / _TEMPLATE),
            n_substeps,
            observation_space=None,
            render_mode=render_mode,
            width=width,
            height=height,
            camera_id=camera_id,
            camera_name=camera_name,
            default_camera_config=DEFAULT_CAMERA_CONFIG if default_camera_config is None else default_camera_config,
        )
        self._setup_indices_and_spaces()

    # ------------------------------------------------------------------ model construction
    def mjcf(self) -> str:
        """The MJCF text of this configuration (the template filled with the constructor arguments)."""
        template = Template((resources.files("tilted_envs") / "assets" / _TEMPLATE).read_text())
        r, fs = self.ball_radius, self.finger_size
        # The finger is heavy next to the 20 g ball and its servos have a time constant (mass / kv) of one
        # physics step, so contacts barely disturb it: a stiff, velocity-tracking pusher like the original
        # arm. A faster servo than the step makes the finger's velocity jump within one step, and the soft
        # contact then throws the ball off the face; a slower one lags the command. The gain is also the
        # servo's stiffness against the ball's load, which the yaw inertia sets (FINGER_YAW_INERTIA).
        finger_mass, finger_inertia, servo_time = self.finger_mass, self.finger_yaw_inertia, self.physics_dt
        yaw_joint = yaw_act = ""
        if self.finger_rotation:
            yaw_joint = f'<joint name="finger_yaw" type="hinge" axis="0 0 1" range="{-self.max_yaw} {self.max_yaw}"/>'
            yaw_act = (
                f'<velocity name="finger_wz" joint="finger_yaw" kv="{finger_inertia / servo_time:.9g}" '
                f'ctrlrange="{-self.max_yaw_rate} {self.max_yaw_rate}"/>'
            )
        density, viscosity, fluidcoef = _drag_to_fluid(
            self.ball_radius, self.ball_mass, self.ball_drag_linear, self.ball_drag_quadratic
        )
        leg_half_height = 0.5 * (self._table_pos[2] - 0.1)
        fill = {
            "timestep": f"{self.physics_dt:.9g}",
            "fluid_density": f"{density:.9g}",
            "fluid_viscosity": f"{viscosity:.9g}",
            "render_width": str(max(self.width, 640)),
            "render_height": str(max(self.height, 480)),
            "leg_half_height": f"{leg_half_height:.6g}",
            "table_height": f"{self._table_pos[2]:.6g}",
            "tilt": f"{self.table_inclination:.9g}",
            "table_geoms": self.layout.mjcf_geoms(),
            "finger_center_z": f"{self.finger_height + 0.5 * fs[2]:.9g}",
            "finger_range_x": f"{-self.finger_limits[0]} {self.finger_limits[0]}",
            "finger_range_y": f"{-self.finger_limits[1]} {self.finger_limits[1]}",
            "finger_yaw_joint": yaw_joint,
            "finger_mass": f"{finger_mass}",
            "finger_inertia": f"{finger_inertia} {finger_inertia} {finger_inertia}",
            "finger_half_size": f"{0.5 * fs[0]:.9g} {0.5 * fs[1]:.9g} {0.5 * fs[2]:.9g}",
            "finger_condim": "3",
            "finger_friction": f"{self.finger_friction * self.ball_friction:.9g} 0 0",
            "contact_solref": f"{2 * self.physics_dt:.9g} 1",  # the stiffest contact MuJoCo allows at this step
            "ball_radius": f"{r:.9g}",
            "ball_mass": f"{self.ball_mass:.9g}",
            "ball_condim": "3",
            "ball_friction": f"{self.table_friction * self.ball_friction:.9g} 0 0",
            "ball_fluidcoef": fluidcoef,
            "finger_kv": f"{finger_mass / servo_time:.9g}",
            "ctrl_range_x": f"{-self.max_speed} {self.max_speed}",
            "ctrl_range_y": f"{-self.max_speed} {self.max_speed}",
            "finger_yaw_actuator": yaw_act,
        }
        return template.substitute(fill)

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = mujoco.MjModel.from_xml_string(self.mjcf())
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    def _setup_indices_and_spaces(self) -> None:
        m = self.model
        self._ball_qpos = int(m.jnt_qposadr[m.joint("ball").id])
        self._ball_qvel = int(m.jnt_dofadr[m.joint("ball").id])
        finger_joints = ["finger_x", "finger_y"] + (["finger_yaw"] if self.finger_rotation else [])
        self._finger_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in finger_joints])
        self._finger_qvel = np.array([m.jnt_dofadr[m.joint(j).id] for j in finger_joints])

        # The observation is an affine map of (qpos, qvel): one matrix product per step.
        nq, nv = m.nq, m.nv
        hx, hy = self.layout.accessible_half_extents
        lx, ly = self.finger_limits
        rot_t = self._table_rot.T
        rows: list[NDArray[np.float64]] = []
        offsets: list[float] = []

        def row() -> NDArray[np.float64]:
            r = np.zeros(nq + nv)
            rows.append(r)
            offsets.append(0.0)
            return r

        def ball_pos_row(axis: int, scale: float) -> None:
            r = row()
            r[self._ball_qpos : self._ball_qpos + 3] = rot_t[axis] / scale
            offsets[-1] = float(-rot_t[axis] @ self._table_pos) / scale

        ball_pos_row(0, hx)
        ball_pos_row(1, hy)
        for axis in (0, 1):
            row()[nq + self._ball_qvel : nq + self._ball_qvel + 3] = rot_t[axis] / self.ball_velocity_scale
        if self.finger_rotation:
            row()[self._finger_qpos[2]] = 1.0 / self.max_yaw
            row()[nq + self._finger_qvel[2]] = 1.0 / self.max_yaw_rate
        row()[self._finger_qpos[0]] = 1.0 / lx
        row()[self._finger_qpos[1]] = 1.0 / ly
        row()[nq + self._finger_qvel[0]] = 1.0 / self.max_speed
        row()[nq + self._finger_qvel[1]] = 1.0 / self.max_speed
        self._obs_dim = len(rows)
        # Three more rows: the ball position in the table frame in metres (for reward, info and trapping).
        for axis in range(3):
            ball_pos_row(axis, 1.0)
        self._state_matrix = np.stack(rows)
        self._state_offset = np.array(offsets)

        # Declared bounds are the physical ranges the values can take (a small margin for contact
        # softness), so that observations always lie in the space. Velocities of the ball: it cannot go
        # faster than a roll down the whole table plus the finger's top speed; 2 m/s is well above that.
        r = self.ball_radius
        ball_bound = [(hx - r) / hx + OBSERVATION_MARGIN, (hy - r) / hy + OBSERVATION_MARGIN]
        vmax = BALL_SPEED_BOUND / self.ball_velocity_scale
        high = [*ball_bound, vmax, vmax]
        if self.finger_rotation:
            high += [FINGER_OBSERVATION_BOUND, RATE_OBSERVATION_BOUND]
        high += [FINGER_OBSERVATION_BOUND, FINGER_OBSERVATION_BOUND, RATE_OBSERVATION_BOUND, RATE_OBSERVATION_BOUND]
        high_arr = np.array(high, dtype=np.float32)
        self.observation_space = spaces.Box(-high_arr, high_arr, dtype=np.float32)
        n_act = len(finger_joints)
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)
        self._action_scale = np.array([self.max_speed, self.max_speed, self.max_yaw_rate][:n_act])
        limits = np.array([lx, ly, self.max_yaw][:n_act])
        # Velocity bounds that keep the finger inside its workspace for a whole control step.
        self._limit_hi = limits / self.control_dt
        self._inv_dt = 1.0 / self.control_dt
        self._trap_depth = self.finger_height - self.ball_radius
        target = self.layout.target
        self._target = (target.x0, target.x1, target.y0, target.y1)
        self._has_holes = bool(self.layout.holes)

    def _set_action_space(self) -> spaces.Box:
        # Replaced in _setup_indices_and_spaces by the normalized [-1, 1] box.
        self.action_space = spaces.Box(-1.0, 1.0, (self.model.nu,), dtype=np.float32)
        return self.action_space

    # ------------------------------------------------------------------ Gymnasium API
    # MujocoEnv annotates observations as float64 and rewards as np.float64; ours are float32 (the observation
    # space's dtype) and a Python float, as Gymnasium's Env allows.
    def step(  # type: ignore[override]
        self, action: NDArray[np.floating]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self._action_scale.shape:
            raise ValueError(f"action must have shape {self._action_scale.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            # MuJoCo would go unstable on it (a warning, MUJOCO_LOG.TXT in the working directory, NaN reward).
            raise ValueError(f"action must be finite, got {a.tolist()}")
        data = self.data
        q = data.qpos[self._finger_qpos]
        # Clip to the action box, scale to velocities, and never command a velocity that would carry the
        # finger past its workspace limit within this control step (it stops at the limit instead).
        velocity = np.clip(
            np.clip(a, -1.0, 1.0) * self._action_scale,
            -self._limit_hi - q * self._inv_dt,
            self._limit_hi - q * self._inv_dt,
        )
        data.ctrl[:] = velocity
        mujoco.mj_step(self.model, data, nstep=self.frame_skip)

        observation, info = self._observe()
        reward = float(info["is_success"]) + self.action_reward(a)
        terminated = self.terminate_when_trapped and info.get("trapped", False)
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, False, info

    def render(self) -> Any:
        """``MujocoEnv.render``: a frame in the offscreen modes; in "human" mode MuJoCo's viewer, opened at the
        first call. Without a display (Linux, neither DISPLAY nor WAYLAND_DISPLAY set) the viewer would abort the
        process with a C assertion of GLFW's, so "human" then warns once and shows nothing: the env still steps,
        and ``gymnasium.utils.env_checker.check_env``, which makes the env in every declared mode, passes on a
        headless machine."""
        if self.render_mode == "human" and sys.platform.startswith("linux") and not _has_display():
            if not self._warned_no_display:
                warnings.warn(NO_DISPLAY_WARNING, stacklevel=2)
                self._warned_no_display = True
            return None
        return super().render()  # type: ignore[no-untyped-call]  # MujocoEnv.render has no annotations

    def reset_model(self) -> NDArray[np.float32]:  # type: ignore[override]  # float32, as in step
        options = self._reset_options or {}
        unknown = set(options) - {"ball_position", "finger_position"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; allowed: 'ball_position', 'finger_position'")
        x = self.np_random.uniform(-self.ball_start_x_range, self.ball_start_x_range)
        ball = np.array([x, self.ball_start_y], dtype=np.float64)
        if "ball_position" in options:
            ball = self._checked_point(
                options["ball_position"], "ball_position", self.layout.accessible_half_extents, self.ball_radius
            )
        finger = ball - np.array([0.0, self.finger_start_offset])
        finger = np.clip(finger, -np.array(self.finger_limits), np.array(self.finger_limits))
        if "finger_position" in options:
            finger = self._checked_point(options["finger_position"], "finger_position", self.finger_limits, 0.0)
        qpos = self.init_qpos.copy()
        qvel = np.zeros_like(self.init_qvel)
        # A ball placed over a hole starts at the bottom of the pit.
        z = self.ball_radius - (self.layout.hole_depth if self.layout.hole_index(*ball) >= 0 else 0.0)
        qpos[self._ball_qpos : self._ball_qpos + 3] = self._table_pos + self._table_rot @ np.array([*ball, z])
        qpos[self._ball_qpos + 3 : self._ball_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
        qpos[self._finger_qpos[0]] = finger[0]
        qpos[self._finger_qpos[1]] = finger[1]
        if self.finger_rotation:
            qpos[self._finger_qpos[2]] = 0.0
        self.set_state(qpos, qvel)  # type: ignore[no-untyped-call]  # MujocoEnv.set_state has no annotations
        observation, self._reset_info = self._observe()
        return observation

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        self._reset_options = options
        try:
            observation, info = super().reset(seed=seed, options=options)
            return observation.astype(np.float32, copy=False), info
        finally:
            self._reset_options = None

    _reset_options: dict[str, Any] | None = None
    _reset_info: dict[str, Any] | None = None

    def _observe(self) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """The observation and the info of the current state: one affine map of (qpos, qvel)."""
        data = self.data
        state = self._state_matrix @ np.concatenate((data.qpos, data.qvel)) + self._state_offset
        bx, by, bz = state[self._obs_dim :].tolist()
        x0, x1, y0, y1 = self._target
        info: dict[str, Any] = {"is_success": x0 <= bx <= x1 and y0 <= by <= y1, "ball_position": np.array((bx, by))}
        if self._has_holes:
            info["trapped"] = bz < self._trap_depth
        observation: NDArray[np.float32] = state[: self._obs_dim].astype(np.float32)
        return observation, info

    def _get_reset_info(self) -> dict[str, Any]:
        assert self._reset_info is not None
        return self._reset_info

    # ------------------------------------------------------------------ helpers
    def action_reward(self, action: NDArray[np.floating]) -> float:
        """The dense part of the reward: ``action_weight * (1 - |a|^2 / n)`` of the action as passed."""
        a = np.asarray(action, dtype=np.float64)
        return self.action_weight * (1.0 - float(a @ a) / a.size)

    def ball_position_3d(self) -> NDArray[np.float64]:
        """The ball centre in the table frame (m)."""
        p = self.data.qpos[self._ball_qpos : self._ball_qpos + 3]
        return np.asarray(self._table_rot.T @ (p - self._table_pos), dtype=np.float64)

    def table_to_world(self, points: Any) -> NDArray[np.float64]:
        """Table-frame points ``[..., 3]`` (m) in the world frame, e.g. to draw markers over a rendering."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1:] != (3,):
            raise ValueError(f"points must have shape [..., 3] (table-frame x, y, z), got {p.shape}")
        return np.asarray(self._table_pos + p @ self._table_rot.T, dtype=np.float64)

    def ball_velocity_3d(self) -> NDArray[np.float64]:
        """The ball's linear velocity in the table frame (m/s)."""
        return np.asarray(self._table_rot.T @ self.data.qvel[self._ball_qvel : self._ball_qvel + 3], dtype=np.float64)

    def finger_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The finger's (x, y[, yaw]) and its velocity, in table frame units (m, rad)."""
        return self.data.qpos[self._finger_qpos].copy(), self.data.qvel[self._finger_qvel].copy()

    @staticmethod
    def _checked_point(value: Any, name: str, half_extents: tuple[float, float], margin: float) -> NDArray[np.float64]:
        p = np.asarray(value, dtype=np.float64)
        hx, hy = half_extents[0] - margin, half_extents[1] - margin
        if p.shape != (2,) or not np.all(np.isfinite(p)) or abs(p[0]) > hx or abs(p[1]) > hy:
            raise ValueError(f"reset option {name}={value!r} must be (x, y) with |x| <= {hx:.4g} and |y| <= {hy:.4g} m")
        return p


NO_DISPLAY_WARNING = (
    "render_mode='human' needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set): nothing is shown; "
    "use render_mode='rgb_array' (with MUJOCO_GL=egl for offscreen rendering)"
)
"""The warning of the first ``render()`` in "human" mode on a machine without a display."""


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _drag_to_fluid(radius: float, mass: float, c1: float, c2: float) -> tuple[float, float, str]:
    """MuJoCo fluid parameters that make a ball rolling at speed v decelerate by ``c1 v + c2 v^2``.

    The original's Bullet damping acts on the ball's linear and (mostly) angular velocity; rolling ties
    the two together (omega = v / r). MuJoCo's ellipsoid fluid model gives, for a sphere of radius r,
    a linear drag force ``6 pi r beta v`` and torque ``8 pi r^3 beta omega`` (viscosity beta), a quadratic
    force ``rho C_b pi r^2 |v| v`` and torque ``rho C_a (8 pi / 15) r^5 |omega| omega`` (density rho).
    For rolling without slipping, a force F and a torque T decelerate the ball by (F + T / r) / (1.4 m).
    We keep the blunt and angular drag coefficients at 1 and choose rho and beta.
    """
    m_eff = 1.4 * mass  # m + I / r^2 for a solid sphere
    linear_per_beta = (6 * math.pi * radius + 8 * math.pi * radius**3 / radius**2) / m_eff
    quad_per_rho = (math.pi * radius**2 + (8 * math.pi / 15) * radius**5 / radius**3) / m_eff
    viscosity = c1 / linear_per_beta
    density = c2 / quad_per_rho
    # Coefficients: blunt drag, slender drag, angular drag, Kutta lift, Magnus lift.
    return density, viscosity, "1 0 1 0 0"
