<!-- Shared by the underwater vehicles, inside their <actuator>: the two stern thrusters
     at the sites of underwater_hull.xml. -->
<mujoco>
  <motor name="thruster_left" class="thruster" site="thruster_left"/>
  <motor name="thruster_right" class="thruster" site="thruster_right"/>
</mujoco>
