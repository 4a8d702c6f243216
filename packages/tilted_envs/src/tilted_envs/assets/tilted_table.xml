<!--
  MJCF template of the tilted-table pushing task (TiltedPushing-v0 / TiltedPushingMaze-v0).

  Placeholders (dollar-prefixed names) are filled by tilted_envs.tilted_pushing.TiltedPushingEnv from its constructor
  arguments and its TableLayout. The table body is tilted about world x by the inclination, so +y of the
  table frame points up the slope; the finger's joints live in that frame.
-->
<mujoco model="tilted_pushing">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="$timestep" integrator="implicitfast" density="$fluid_density" viscosity="$fluid_viscosity"/>
  <size memory="2M"/>

  <visual>
    <global offwidth="$render_width" offheight="$render_height"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.75" rgb2="0.15 0.18 0.22" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.42 0.44 0.46" rgb2="0.36 0.38 0.40" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="table_wood" rgba="0.63 0.45 0.28 1"/>
    <material name="barrier" rgba="0.45 0.31 0.19 1"/>
    <material name="hole" rgba="0.12 0.09 0.07 1"/>
    <material name="target" rgba="0.9 0.1 0.1 1"/>
    <material name="ball" rgba="0.95 0.95 0.95 1" specular="0.5"/>
    <material name="finger" rgba="0.08 0.08 0.08 1"/>
    <material name="socket" rgba="0.5 0.5 0.5 1"/>
  </asset>

  <default>
    <default class="table">
      <!-- contype 1: collides with the ball (conaffinity 3), never with the finger (contype 2). -->
      <geom contype="1" conaffinity="0" priority="0" friction="0 0 0" condim="3"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0.3 -0.6 2.0" dir="-0.15 0.3 -1" directional="true" castshadow="true"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="floor" contype="0" conaffinity="0" group="1"/>
    <geom name="table_leg" type="box" pos="0 0 $leg_half_height" size="0.08 0.08 $leg_half_height" material="socket"
          contype="0" conaffinity="0" group="1"/>

    <body name="table" pos="0 0 $table_height" euler="$tilt 0 0">
      $table_geoms

      <body name="finger" pos="0 0 $finger_center_z" gravcomp="1">
        <joint name="finger_x" type="slide" axis="1 0 0" range="$finger_range_x"/>
        <joint name="finger_y" type="slide" axis="0 1 0" range="$finger_range_y"/>
        $finger_yaw_joint
        <inertial pos="0 0 0" mass="$finger_mass" diaginertia="$finger_inertia"/>
        <geom name="finger" type="box" size="$finger_half_size" material="finger"
              contype="2" conaffinity="0" priority="2" condim="$finger_condim" friction="$finger_friction"
              solref="$contact_solref"/>
      </body>
    </body>

    <body name="ball" pos="0 0 1">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="$ball_radius" mass="$ball_mass" material="ball"
            contype="1" conaffinity="3" priority="1" condim="$ball_condim" friction="$ball_friction"
            solref="$contact_solref" fluidshape="ellipsoid" fluidcoef="$ball_fluidcoef"/>
    </body>
  </worldbody>

  <actuator>
    <!-- Stiff velocity servos: the finger tracks the commanded velocity like the original's industrial arm. -->
    <velocity name="finger_vx" joint="finger_x" kv="$finger_kv" ctrlrange="$ctrl_range_x"/>
    <velocity name="finger_vy" joint="finger_y" kv="$finger_kv" ctrlrange="$ctrl_range_y"/>
    $finger_yaw_actuator
  </actuator>
</mujoco>
