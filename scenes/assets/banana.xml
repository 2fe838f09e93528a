<!-- Banana pick and place: a banana on a plate at the right end of the table,
     flanked by an apple and an orange that block a grasp from the sides;
     the target bowl (built in scenes/tasks/banana.py) at the left end. -->
<mujoco model="banana">
  <include file="kitchen.xml"/>
  <asset>
    <material name="banana" rgba="0.96 0.84 0.25 1"/>
  </asset>
  <worldbody>
    <geom name="plate" class="furniture" type="cylinder" pos="0.48 -0.22 0.106" size="0.12 0.006" material="ceramic"/>
    <!-- A curved banana lying on its side along x, its curve in the plate's
         plane (the only way a banana rests stably): three capsules of one
         rigid body on the plate (top at z = 0.112). -->
    <body name="banana" pos="0.48 -0.22 0.130">
      <freejoint name="banana"/>
      <geom name="banana_mid" class="prop" type="capsule" fromto="-0.04 0 0 0.04 0 0" size="0.018" mass="0.06" material="banana"/>
      <geom name="banana_front" class="prop" type="capsule" fromto="0.04 0 -0.002 0.085 0.018 -0.002" size="0.016" mass="0.03" material="banana"/>
      <geom name="banana_back" class="prop" type="capsule" fromto="-0.04 0 -0.002 -0.085 0.018 -0.002" size="0.016" mass="0.03" material="banana"/>
    </body>
    <!-- 14 mm from the banana on either side: no room for a finger. condim 6
         adds rolling friction, without which a sphere on a plate never stops. -->
    <body name="apple" pos="0.49 -0.15 0.150">
      <freejoint name="apple"/>
      <geom name="apple" class="prop" type="sphere" size="0.038" mass="0.18" condim="6" rgba="0.78 0.12 0.1 1"/>
    </body>
    <body name="orange" pos="0.49 -0.29 0.152">
      <freejoint name="orange"/>
      <geom name="orange" class="prop" type="sphere" size="0.04" mass="0.2" condim="6" rgba="0.98 0.55 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
