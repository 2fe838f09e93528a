<!-- Rotation experiment: the gripper holds a laser pointer (added to the
     gripper in scenes/tasks/rotation.py); coloured circles on a board. -->
<mujoco model="rotation">
  <include file="kitchen.xml"/>
  <worldbody>
    <body name="board">
      <geom name="board" class="furniture" type="box" pos="1.0 0 0.45" size="0.01 0.45 0.33" rgba="0.97 0.97 0.97 1"/>
    </body>
    <!-- The laser dot: a marker the task moves to where the beam lands. -->
    <body name="laser_dot" mocap="true" pos="0.989 0 0.434">
      <geom name="laser_dot" class="decor" type="sphere" size="0.006" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>
