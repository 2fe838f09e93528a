<!--
The kitchen workspace shared by every task scene, in the robot base frame:
z up, x forward (the way the seated user faces), y to the user's left.
The arm is mounted on the right side of a wheelchair, so the user sits at +y.
-->
<mujoco model="kitchen">
  <!-- The robot, its base at the world origin. -->
  <include file="gen3.xml"/>
  <!-- 2 ms physics step and implicitfast, as the reference file asks.
       Elliptic friction cones with impratio 10 make friction stiff enough
       that held objects do not creep out of the grip: a banana held by one
       end drifted 60 mm in 5 s with the defaults, 3 mm with these, at the
       same cost per step (tests/scenes/test_grasp.py). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="1280" offheight="800" azimuth="200" elevation="-25"/>
    <quality shadowsize="4096"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.4 0.4 0.4" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.93 0.94 0.96" rgb2="0.72 0.76 0.82" width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.82 0.80 0.76" rgb2="0.74 0.72 0.68" width="300" height="300"/>
    <material name="floor" texture="floor" texrepeat="6 6" reflectance="0.05"/>
    <texture name="wood" type="2d" builtin="flat" rgb1="0.70 0.55 0.38" width="64" height="64" mark="random" random="0.15" markrgb="0.62 0.48 0.32"/>
    <material name="wood" texture="wood" rgba="1 1 1 1"/>
    <material name="cupboard" rgba="0.93 0.92 0.88 1"/>
    <material name="ceramic" rgba="0.88 0.92 0.95 1" specular="0.6"/>
    <material name="metal" rgba="0.55 0.56 0.58 1" specular="0.8"/>
    <material name="wall" rgba="0.90 0.88 0.84 1"/>
  </asset>

  <default>
    <default class="furniture">
      <!-- The world collides with itself and with the robot (contype 1,
           conaffinity 1|2); robot geoms have contype 2, conaffinity 1. -->
      <geom contype="1" conaffinity="3" condim="3" friction="0.8 0.02 0.001" group="0"/>
    </default>
    <default class="prop">
      <geom contype="1" conaffinity="3" condim="3" friction="0.8 0.02 0.001" group="1" solref="0.004 1"/>
    </default>
    <default class="decor">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0.4 0.6 2.2" dir="0 -0.2 -1" directional="true" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <light name="fill" pos="-0.8 0.8 1.5" dir="0.6 -0.4 -0.6" diffuse="0.25 0.25 0.25" castshadow="false"/>
    <!-- Floor 0.62 m below the robot base: the arm is mounted on the
         wheelchair at about armrest height. -->
    <geom name="floor" class="furniture" type="plane" pos="0 0 -0.62" size="3 3 0.05" material="floor"/>
    <geom name="wall" class="furniture" type="box" pos="1.15 0 0.4" size="0.02 1.6 1.02" material="wall"/>
    <!-- Table top at z = 0.10 (0.72 m above the floor), x 0.27-0.97, y +-0.6.
         Everything on it is within the arm's top-down reach (wrist centre at
         most 0.735 m from the joint-2 axis). -->
    <body name="table">
      <geom name="table_top" class="furniture" type="box" pos="0.62 0 0.08" size="0.35 0.6 0.02" material="wood"/>
      <geom name="table_leg_1" class="furniture" type="box" pos="0.31 0.56 -0.26" size="0.025 0.025 0.32" material="wood"/>
      <geom name="table_leg_2" class="furniture" type="box" pos="0.31 -0.56 -0.26" size="0.025 0.025 0.32" material="wood"/>
      <geom name="table_leg_3" class="furniture" type="box" pos="0.93 0.56 -0.26" size="0.025 0.025 0.32" material="wood"/>
      <geom name="table_leg_4" class="furniture" type="box" pos="0.93 -0.56 -0.26" size="0.025 0.025 0.32" material="wood"/>
    </body>
    <!-- The wheelchair: the arm's mount post and the seat beside it. -->
    <body name="wheelchair">
      <geom name="mount_post" class="furniture" type="cylinder" fromto="0 0 -0.62 0 0 -0.005" size="0.045" material="metal"/>
      <geom name="seat" class="decor" type="box" pos="-0.14 0.36 -0.15" size="0.22 0.22 0.04" rgba="0.18 0.18 0.2 1"/>
      <geom name="backrest" class="decor" type="box" pos="-0.36 0.36 0.13" size="0.03 0.22 0.28" rgba="0.18 0.18 0.2 1"/>
      <geom name="armrest" class="decor" type="box" pos="-0.12 0.12 -0.04" size="0.2 0.03 0.015" rgba="0.18 0.18 0.2 1"/>
    </body>
    <!-- The participant's default viewpoint: eyes of a seated user at +y. -->
    <body name="user_view_target" pos="0.6 -0.08 0.2"/>
    <camera name="user_view" pos="-0.32 0.42 0.75" mode="targetbody" target="user_view_target" fovy="60"/>
    <!-- A close look at the gripper's start pose, from the user's left: for
         pictures of the control frames. -->
    <body name="gripper_view_target" pos="0.47 0 0.44"/>
    <camera name="gripper_view" pos="0.2 0.36 0.62" mode="targetbody" target="gripper_view_target" fovy="42"/>
  </worldbody>
</mujoco>
