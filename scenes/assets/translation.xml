<!-- Translation experiment: a goalpost whose opening is a short channel, so
     the gripper passes only when it points along the channel. The task moves
     the goalpost (a mocap body) to one of two positions per trial. Its frame:
     x along the channel (the way through), y across, z up. -->
<mujoco model="translation">
  <include file="kitchen.xml"/>
  <asset>
    <material name="post" rgba="0.2 0.55 0.3 1"/>
  </asset>
  <worldbody>
    <body name="goalpost" mocap="true" pos="0.66 0 0.40">
      <!-- Opening: 0.14 m wide (|y| < 0.07), 0.16 m tall (|z| < 0.08), 0.10 m deep. -->
      <geom name="post_left" class="furniture" type="box" pos="0 0.08 0" size="0.05 0.01 0.09" material="post"/>
      <geom name="post_right" class="furniture" type="box" pos="0 -0.08 0" size="0.05 0.01 0.09" material="post"/>
      <geom name="crossbar_top" class="furniture" type="box" pos="0 0 0.09" size="0.05 0.09 0.01" material="post"/>
      <geom name="crossbar_bottom" class="furniture" type="box" pos="0 0 -0.09" size="0.05 0.09 0.01" material="post"/>
      <!-- Stand down to the table top (z = 0.10), 1 mm clear of it. -->
      <geom name="stand" class="furniture" type="cylinder" fromto="0 0 -0.1 0 0 -0.294" size="0.012" material="metal"/>
      <geom name="foot" class="furniture" type="cylinder" pos="0 0 -0.294" size="0.06 0.005" material="metal"/>
    </body>
  </worldbody>
</mujoco>
