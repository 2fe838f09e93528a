<!-- Free practice for the tutorials: the kitchen table with two blocks and a
     mug to push, pick up and put down. Nothing on it is a goal: the practice
     task never succeeds (scenes/tasks/practice.py). Everything stands in front
     of the gripper's start pose, below it and clear of it. -->
<mujoco model="practice">
  <include file="kitchen.xml"/>
  <asset>
    <material name="block_red" rgba="0.80 0.22 0.18 1"/>
    <material name="block_blue" rgba="0.20 0.40 0.80 1"/>
    <material name="mug" rgba="0.30 0.62 0.52 1" specular="0.4"/>
  </asset>
  <worldbody>
    <!-- 5 cm cubes (the open gripper spans 8.5 cm), resting on the table top
         (z = 0.10). -->
    <body name="block_red" pos="0.50 -0.16 0.125">
      <freejoint name="block_red"/>
      <geom name="block_red" class="prop" type="box" size="0.025 0.025 0.025" mass="0.08" material="block_red"/>
    </body>
    <body name="block_blue" pos="0.62 0.02 0.125">
      <freejoint name="block_blue"/>
      <geom name="block_blue" class="prop" type="box" size="0.025 0.025 0.025" mass="0.08" material="block_blue"/>
    </body>
    <!-- A mug: a solid 7 cm cylinder, 9 cm tall, its handle toward the user (+y). -->
    <body name="mug" pos="0.50 0.20 0.145">
      <freejoint name="mug"/>
      <geom name="mug_body" class="prop" type="cylinder" size="0.035 0.045" mass="0.22" material="mug"/>
      <geom name="mug_handle_top" class="prop" type="box" pos="0 0.047 0.025" size="0.008 0.014 0.006" mass="0.01" material="mug"/>
      <geom name="mug_handle_side" class="prop" type="box" pos="0 0.055 0" size="0.008 0.006 0.025" mass="0.01" material="mug"/>
      <geom name="mug_handle_bottom" class="prop" type="box" pos="0 0.047 -0.025" size="0.008 0.014 0.006" mass="0.01" material="mug"/>
    </body>
  </worldbody>
</mujoco>
