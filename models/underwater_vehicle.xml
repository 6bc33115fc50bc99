<!-- A slender underwater vehicle of the REMUS-100 class in the horizontal plane.
     Hull: 1.6 m long, 0.19 m across (Fossen, Marine Systems Simulator, remus100.m, after
     Prestero 2001), modelled as the prolate spheroid of those axes. Its mass is that of the
     water it displaces (geom density = medium density): neutrally buoyant, 30.2 kg in water
     of 1000 kg/m^3 (Fossen's 31 kg is the same spheroid in sea water, 1026 kg/m^3).
     MuJoCo has no buoyancy; with weight and buoyancy cancelling, the vehicle stays level
     at constant depth, which the planar joints (slide x, slide y, hinge yaw) impose.

     Hydrodynamics come from MuJoCo's ellipsoid fluid model (fluidshape="ellipsoid", the
     default fluidcoef: blunt drag .5, slender drag .25, angular drag 1.5, Kutta and Magnus
     lift 1). A current is the medium's velocity, option/wind: drag and lift act on the
     velocity relative to the water. The default slender drag makes the surge drag larger
     than a streamlined REMUS's; the thrust limits below are sized to this drag, so that
     the ratio that matters here, top speed through the water, is REMUS-like (about 2 m/s).

     Added mass. The fluid model applies the velocity-dependent terms of the added mass
     (the Munk moment and the like) but never the acceleration term -M_A nudot, which must
     sit in the inertia. For this spheroid Lamb's k-factors (as in remus100.m) give M_A =
     rho V diag(k1, k2, k') with, as MuJoCo computes them (geom_fluid virtual mass and
     inertia): surge 0.82 kg (small), sway 28.7 kg (large: the body pushes water sideways),
     yaw 3.34 kg m^2. They are the armatures of the three joints. Surge and sway added mass
     differ, so they must act along the hull's axes: the system turns the slide axes to the
     heading before every step (nsa/systems/underwater_vehicle.py), a change of coordinates
     that leaves the position and velocity as they are. tests/test_underwater_vehicle.py
     checks these numbers against the compiled model's.

     The water, the thruster class, the hull and its thrusters are shared with
     underwater_heave.xml: models/common/underwater_{medium,hull,thrusters}.xml. -->
<mujoco model="underwater_vehicle">
  <include file="common/visual.xml"/>
  <include file="common/underwater_medium.xml"/>

  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <body name="hull">
      <joint name="surge" type="slide" axis="1 0 0" armature="0.818"/>
      <joint name="sway" type="slide" axis="0 1 0" armature="28.69"/>
      <joint name="yaw" type="hinge" axis="0 0 1" armature="3.339"/>
      <include file="common/underwater_hull.xml"/>
    </body>
  </worldbody>

  <actuator>
    <include file="common/underwater_thrusters.xml"/>
  </actuator>
</mujoco>
