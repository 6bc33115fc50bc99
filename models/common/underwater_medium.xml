<!-- Shared by the underwater vehicles (underwater_vehicle.xml, underwater_heave.xml), at
     their top level: the water (density and viscosity for MuJoCo's fluid model, the
     time step) and the thruster class. The hull itself is underwater_hull.xml.

     Thruster: a force along its site's gear direction, in N. The range is the thrust
     limit, asymmetric: a propeller pushes harder forwards (130 N) than in reverse (65 N).
     Two stern thrusters at full forward thrust hold about 2 m/s through the water. -->
<mujoco>
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.01" integrator="implicitfast" density="1000" viscosity="1e-3"/>
  <default>
    <default class="thruster">
      <motor ctrlrange="-65 130" gear="1 0 0 0 0 0"/>
    </default>
  </default>
</mujoco>
