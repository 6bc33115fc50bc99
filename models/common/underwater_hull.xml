<!-- Shared by the underwater vehicles, inside their body "hull" (after its joints): the
     REMUS-100-class hull and its two stern thruster sites. underwater_vehicle.xml says
     where the numbers come from (dimensions, neutral buoyancy, added mass). -->
<mujoco>
  <geom name="hull" type="ellipsoid" size=".8 .095 .095" density="1000"
        fluidshape="ellipsoid" contype="0" conaffinity="0" rgba=".95 .75 .15 1"/>
  <geom name="nose" type="sphere" size=".03" pos=".78 0 .05" mass="0" contype="0"
        conaffinity="0" rgba=".2 .2 .2 1"/>
  <!-- Two stern thrusters 0.1 m to either side of the axis: together surge force,
       in opposition yaw moment; nothing pushes sideways. -->
  <site name="thruster_left" pos="-.75 .1 0" size=".02" rgba=".2 .2 .8 1"/>
  <site name="thruster_right" pos="-.75 -.1 0" size=".02" rgba=".2 .2 .8 1"/>
</mujoco>
