"""The underwater vehicle with heave, `models/underwater_heave.xml`: the seed's Example 2,
a 4-state, 3-input system with no cross product.

State x = (x, y, z, heading) of the hull's centre; input u = (surge speed through the
water, heave speed, yaw rate); xdot = f(x) + J(heading) u with J of `DepthPose` and f the
horizontal current (zero in the default benchmark). Everything else is the underwater
vehicle's (nsa/systems/underwater_vehicle.py): the same hull, thrusters and water (shared
MJCF includes), MuJoCo's fluid forces, the slides turned to the heading, the current and
its observer, and the inner loops, here three (surge speed, heave speed, yaw rate) through
the allocation of three thrusts. The model's hull is neutrally buoyant by gravcomp.

The null direction of J+ is the unicycle's, (-sin, cos, 0, 0), and the Lie bracket of
surge and yaw spans it; heave is decoupled from it. NSA's skew-symmetric form therefore
pairs (surge, yaw) and leaves heave in the kernel of Omega (docs/method.md, "NSA beyond
3-D"): `skew_pairs = [[0, 2]]`.
"""

from __future__ import annotations

import numpy as np

from nsa.systems.planar import DepthPose
from nsa.systems.underwater_vehicle import UnderwaterVehicle


class UnderwaterHeave(DepthPose, UnderwaterVehicle):
    name = "underwater_heave"
    input_names = ("surge_speed", "heave_speed", "yaw_rate")
    loops = ("surge", "heave", "yaw")
    rate_names = ("surge_speed", "sway_speed", "heave_speed", "yaw_rate")
    rate_angular = (False, False, False, True)
    required = {
        "body": ("hull",),
        "joint": ("surge", "sway", "heave", "yaw"),
        "geom": ("hull",),
        "actuator": ("thruster_left", "thruster_right", "thruster_heave"),
    }

    def _set_other(self, q: np.ndarray, x0: np.ndarray) -> None:
        q[:, self._q["heave"]] = x0[:, 2]  # the heave slide is world-vertical: z itself
