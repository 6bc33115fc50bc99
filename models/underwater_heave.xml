<!-- The underwater vehicle of underwater_vehicle.xml with heave: the same hull, water and
     stern thrusters (models/common/underwater_{medium,hull,thrusters}.xml, shared), plus a
     vertical slide and a vertical thruster. Example 2 of the seed, 4 states (x, y, z, yaw)
     and 3 inputs (surge speed, heave speed, yaw rate).

     Neutral buoyancy. The hull's density is the water's, so buoyancy equals weight; MuJoCo
     has no buoyancy, and with a vertical joint the weight must be cancelled explicitly:
     gravcomp="1" applies the body's weight upwards at its centre of mass, which is where
     the buoyancy of a uniform hull acts. The vehicle then hovers at any depth with no
     thrust (tests/test_underwater_vehicle.py checks it).

     Added mass in heave: the spheroid is axisymmetric, so its heave added mass is its sway
     added mass, 28.69 kg (rho times MuJoCo's virtual mass, as for the other joints).

     Heave thruster: one vertical thruster at the centre of the hull (a hovering AUV's
     tunnel thruster, here through the centre of mass so that it adds no pitch, which the
     joints do not have anyway), symmetric, +-40 N: about 0.6 m/s of heave through still
     water against the hull's broadside drag. -->
<mujoco model="underwater_heave">
  <include file="common/visual.xml"/>
  <include file="common/underwater_medium.xml"/>

  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <body name="hull" gravcomp="1">
      <joint name="surge" type="slide" axis="1 0 0" armature="0.818"/>
      <joint name="sway" type="slide" axis="0 1 0" armature="28.69"/>
      <joint name="heave" type="slide" axis="0 0 1" armature="28.69"/>
      <joint name="yaw" type="hinge" axis="0 0 1" armature="3.339"/>
      <include file="common/underwater_hull.xml"/>
      <site name="thruster_heave" pos="0 0 0" size=".02" rgba=".2 .8 .2 1"/>
    </body>
  </worldbody>

  <actuator>
    <include file="common/underwater_thrusters.xml"/>
    <motor name="thruster_heave" site="thruster_heave" gear="0 0 1 0 0 0" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
