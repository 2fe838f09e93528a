<!-- Cabinet opening: a cupboard on the table whose door, hinged on its right
     edge (seen from the robot), starts closed (scenes/tasks/cabinet.py); its
     handle, a bar on two standoffs 35 mm proud of the panel, is the way in. -->
<mujoco model="cabinet">
  <include file="kitchen.xml"/>
  <worldbody>
    <!-- Carcass: front at x = 0.70, y from -0.30 to 0.06, z from 0.10 to 0.48. -->
    <body name="cabinet">
      <geom name="cabinet_bottom" class="furniture" type="box" pos="0.825 -0.12 0.1075" size="0.125 0.18 0.0075" material="cupboard"/>
      <geom name="cabinet_top" class="furniture" type="box" pos="0.825 -0.12 0.4725" size="0.125 0.18 0.0075" material="cupboard"/>
      <geom name="cabinet_back" class="furniture" type="box" pos="0.9425 -0.12 0.29" size="0.0075 0.18 0.175" material="cupboard"/>
      <geom name="cabinet_left" class="furniture" type="box" pos="0.825 0.0525 0.29" size="0.125 0.0075 0.175" material="cupboard"/>
      <geom name="cabinet_right" class="furniture" type="box" pos="0.825 -0.2925 0.29" size="0.125 0.0075 0.175" material="cupboard"/>
      <geom name="cabinet_shelf" class="furniture" type="box" pos="0.83 -0.12 0.29" size="0.11 0.165 0.006" material="cupboard"/>
    </body>
    <!-- Door frame origin on the hinge axis; the panel extends along +y.
         Positive angle opens the door toward the robot. Friction keeps it
         where the participant leaves it. -->
    <body name="door" pos="0.688 -0.30 0.29">
      <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 2.3" damping="0.3" frictionloss="0.15" armature="0.01"/>
      <geom name="door_panel" class="prop" type="box" pos="0 0.18 0" size="0.01 0.18 0.18" mass="1.2" rgba="0.62 0.72 0.78 1"/>
      <geom name="door_handle" class="prop" type="capsule" fromto="-0.045 0.32 -0.06 -0.045 0.32 0.06" size="0.008" mass="0.05" material="metal"/>
      <geom name="door_handle_top" class="prop" type="capsule" fromto="-0.01 0.32 0.06 -0.045 0.32 0.06" size="0.007" mass="0.01" material="metal"/>
      <geom name="door_handle_bottom" class="prop" type="capsule" fromto="-0.01 0.32 -0.06 -0.045 0.32 -0.06" size="0.007" mass="0.01" material="metal"/>
    </body>
  </worldbody>
</mujoco>
