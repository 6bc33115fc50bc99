<!-- A free-floating space robot: a small satellite base carrying a 4-joint arm and two
     reaction wheels, in orbit (no gravity, no contact). Units: m, kg, s, rad/s, N m.

     Scale. The base is a 0.5 m cube of 40 kg, the microsatellite class (10-100 kg, e.g. the
     50 kg-class microsatellites built around 50 x 50 x 50 cm buses); as a uniform box its
     principal inertia is m (a^2 + b^2) / 12 = 40 * 0.5 / 12 = 1.67 kg m^2. The arm is 4 kg,
     10% of the base and 1.25 m long: on the large end of what space manipulators carry
     relative to their base (ETS-VII: a 150 kg arm on a 2.5 t satellite, 6%), so that its
     motion turns the base noticeably, as this benchmark needs. Extended, its inertia about
     the base centre (about 2.3 kg m^2) exceeds the base's own.

     Actuation. Two reaction wheels spin about the base's x and y axes; nothing but the arm
     turns the base about z. The arm: shoulder yaw (about base z, on the +x face), shoulder
     pitch, elbow and wrist pitch (about the yawed y axis). At qpos = 0 the arm points straight
     out along +x. So with the arm's 4 rates and the wheels' 2, the 7 coordinates (attitude 3,
     arm angles 4) have 6 inputs: the null direction of J+ is the base's z axis coupled to the
     arm's yaw, and only arm motions that enclose area (extend, yaw, retract, yaw back) turn
     the base about z without leaving the arm displaced: the system is underactuated.

     Angular momentum about the COM is conserved: no gravity (option), no contacts (every
     geom contype = conaffinity = 0), and the actuators' torques are internal (a joint motor
     pushes its two bodies equally and oppositely). tests/test_floating_arm.py checks J from
     it against mj_angmomMat and against the simulated motion. -->
<mujoco model="floating_arm">
  <compiler angle="degree" autolimits="true"/>
  <!-- RK4 at 10 ms, as the tailed robot and for its reason: the benchmark is about the
       momentum the arm and wheels exchange with the base, which a first-order integrator
       drifts. The fastest motion is the servos' speed loops (time constants 40-100 ms below,
       kv dt / I <= 0.25, stable for explicit RK4); the controlled motion takes seconds. -->
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <include file="common/visual.xml"/>

  <asset>
    <material name="base" rgba=".75 .72 .55 1"/>
    <material name="panel" rgba=".12 .18 .45 1"/>
    <material name="link" rgba=".85 .85 .88 1"/>
    <material name="motor" rgba=".2 .2 .2 1"/>
    <material name="wheel" rgba=".8 .4 .1 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
    <!-- Arm joints: harmonic-drive servos. armature is the rotor inertia reflected through
         the gearbox: a small brushless rotor of about 5e-6 kg m^2 through a 100:1 harmonic
         drive gives 5e-6 * 100^2 = 0.05 kg m^2. damping: gearbox viscous loss, small beside
         the servo's speed loop. -->
    <default class="arm">
      <joint type="hinge" armature=".05" damping=".05"/>
      <!-- Velocity servos: ctrlrange is the speed limit, 0.3 rad/s (17 deg/s), forcerange
           the torque limit. Space manipulators move slowly (a few to some tens of deg/s);
           without gravity their joints need torque only to accelerate the links. -->
      <velocity ctrlrange="-.3 .3"/>
    </default>
    <!-- Reaction wheels: a 0.5 kg disc of 50 mm radius, I = m r^2 / 2 = 6.25e-4 kg m^2, up
         to 500 rad/s (4800 rpm): 0.31 N m s of momentum storage and 30 mN m of torque, the
         range of small-satellite wheels (0.1-1 N m s, 10-100 mN m). The wheel's hinge is
         unlimited. kv = 6.25e-3 N m s: a speed loop time constant I / kv of 0.1 s; errors
         over 4.8 rad/s saturate the torque. -->
    <default class="wheel">
      <joint type="hinge" damping="1e-6"/>
      <velocity kv="6.25e-3" ctrlrange="-500 500" forcerange="-.03 .03"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <body name="base">
      <freejoint name="root"/>
      <!-- 40 kg uniform cube, 0.5 m: 1.67 kg m^2 about each axis. -->
      <geom name="base" type="box" size=".25 .25 .25" material="base" mass="40"/>
      <!-- Solar panels and the camera-facing marker are drawn only: their mass is in the
           base's 40 kg. -->
      <geom name="panel_left" type="box" size=".2 .4 .005" pos="0 .66 0" material="panel" mass="0"/>
      <geom name="panel_right" type="box" size=".2 .4 .005" pos="0 -.66 0" material="panel" mass="0"/>
      <geom name="top" type="cylinder" size=".06 .02" pos="0 0 .26" rgba=".9 .2 .2 1" mass="0"/>
      <!-- A 3-D view that follows the robot's centre of mass, from the side (-y) and
           above, aimed at the arm (orientation fixed in the world). -->
      <camera name="track" mode="trackcom" pos=".8 -3.2 1.3" xyaxes=".996 .093 0 -.035 .373 .927"/>

      <body name="wheel_x" pos="-.1 0 -.1">
        <joint name="wheel_x" class="wheel" axis="1 0 0"/>
        <geom name="wheel_x" type="cylinder" size=".05 .012" zaxis="1 0 0" material="wheel" mass=".5"/>
      </body>
      <body name="wheel_y" pos="-.1 -.1 .1">
        <joint name="wheel_y" class="wheel" axis="0 1 0"/>
        <geom name="wheel_y" type="cylinder" size=".05 .012" zaxis="0 1 0" material="wheel" mass=".5"/>
      </body>

      <!-- Shoulder on the +x face. Link 1: the yaw-to-pitch hub with the shoulder-pitch
           motor, 1 kg. Links 2 and 3: 0.5 m carbon tubes with the next motor at the far end,
           1 kg each. Link 4: the wrist, 0.15 m, with a 0.5 kg end effector. Ranges: a
           joint's sweep before a link would hit the base or the next link. -->
      <body name="link1" pos=".25 0 0">
        <joint name="shoulder_yaw" class="arm" axis="0 0 1" range="-90 90"/>
        <geom name="hub" type="cylinder" size=".05 .05" pos=".05 0 0" material="motor" mass="1"/>
        <body name="link2" pos=".1 0 0">
          <joint name="shoulder_pitch" class="arm" axis="0 1 0" range="-90 90"/>
          <geom name="upper" type="capsule" fromto="0 0 0 .45 0 0" size=".025" material="link" mass=".5"/>
          <geom name="elbow_motor" type="cylinder" size=".04 .04" pos=".5 0 0" zaxis="0 1 0" material="motor" mass=".5"/>
          <body name="link3" pos=".5 0 0">
            <joint name="elbow" class="arm" axis="0 1 0" range="-135 135"/>
            <geom name="fore" type="capsule" fromto="0 0 0 .45 0 0" size=".02" material="link" mass=".5"/>
            <geom name="wrist_motor" type="cylinder" size=".03 .03" pos=".5 0 0" zaxis="0 1 0" material="motor" mass=".5"/>
            <body name="link4" pos=".5 0 0">
              <joint name="wrist" class="arm" axis="0 1 0" range="-90 90"/>
              <geom name="hand" type="box" size=".075 .04 .04" pos=".075 0 0" material="motor" mass=".5"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Arm servo gains: kv sets the speed loop time constant I / kv, with I the joint's
       inertia (armature included) at qpos = 0: about 1.9, 1.5, 0.4 and 0.06 kg m^2 from the
       shoulder out, so kv = 20, 15, 5 and 1.5 N m s give 0.04-0.1 s. Torque limits: what
       accelerates the joint's load to full speed in about 0.1 s, I * 0.3 / 0.1. -->
  <actuator>
    <velocity name="shoulder_yaw" joint="shoulder_yaw" class="arm" kv="20" forcerange="-6 6"/>
    <velocity name="shoulder_pitch" joint="shoulder_pitch" class="arm" kv="15" forcerange="-5 5"/>
    <velocity name="elbow" joint="elbow" class="arm" kv="5" forcerange="-1.5 1.5"/>
    <velocity name="wrist" joint="wrist" class="arm" kv="1.5" forcerange="-.3 .3"/>
    <velocity name="wheel_x" joint="wheel_x" class="wheel"/>
    <velocity name="wheel_y" joint="wheel_y" class="wheel"/>
  </actuator>
</mujoco>
