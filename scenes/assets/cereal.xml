<!-- Cereal pick and pour: a cereal box stands in an open overhead cabinet
     (open toward the robot); the box is open at the top only. The box walls,
     its particles and the bowl are built in scenes/tasks/cereal.py. -->
<mujoco model="cereal">
  <include file="kitchen.xml"/>
  <worldbody>
    <!-- Overhead cabinet on the wall, to the right: floor top at z = 0.42,
         ceiling at z = 0.74, open front at x = 0.62, y from -0.45 to -0.05. -->
    <body name="overhead_cabinet">
      <geom name="shelf_floor" class="furniture" type="box" pos="0.79 -0.25 0.41" size="0.17 0.2 0.01" material="cupboard"/>
      <geom name="shelf_ceiling" class="furniture" type="box" pos="0.79 -0.25 0.75" size="0.17 0.2 0.01" material="cupboard"/>
      <geom name="shelf_back" class="furniture" type="box" pos="0.97 -0.25 0.58" size="0.01 0.2 0.18" material="cupboard"/>
      <geom name="shelf_left" class="furniture" type="box" pos="0.79 -0.04 0.58" size="0.17 0.01 0.18" material="cupboard"/>
      <geom name="shelf_right" class="furniture" type="box" pos="0.79 -0.46 0.58" size="0.17 0.01 0.18" material="cupboard"/>
    </body>
  </worldbody>
</mujoco>
