"""What every unicycle-like system shares: a planar pose and the unicycle's kinematics.

State x = (x, y, heading); input u = (forward speed, yaw rate); xdot = f + J(heading) u with
J = [[cos, 0], [sin, 0], [0, 1]]. The wheeled unicycle and the underwater vehicle (whose
forward speed is through the water, and whose drift is the current) both are this.
DepthPose adds a depth z driven by a heave speed of its own, decoupled from the rest.
"""

from __future__ import annotations

import numpy as np

from nsa.systems.base import Measure, System


class PlanarPose(System):
    """A System whose control state is a planar pose driven like a unicycle."""

    state_names = ("x", "y", "heading")
    angular = (False, False, True)
    measures = (
        Measure("position", (0, 1), "m"),
        Measure("heading", (2,), "deg", float(np.rad2deg(1.0))),
    )

    @staticmethod
    def jacobian(x: np.ndarray) -> np.ndarray:
        """J(x) (B, 3, 2): the forward speed along the heading, the yaw rate turns it."""
        J = np.zeros((len(x), 3, 2))
        J[:, 0, 0] = np.cos(x[:, 2])
        J[:, 1, 0] = np.sin(x[:, 2])
        J[:, 2, 1] = 1.0
        return J

    def null_space_line(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # With the heading at the target, J+ annihilates the sideways direction
        # t = (-sin, cos, 0): IKC stops wherever the position error points along it.
        h = float(target[self.state_names.index("heading")])
        return self.to_display(target)[:2], np.array([-np.sin(h), np.cos(h)])


class DepthPose(PlanarPose):
    """A planar pose plus depth: x = (x, y, z, heading), u = (forward speed, heave speed,
    yaw rate), J = [[cos, 0, 0], [sin, 0, 0], [0, 1, 0], [0, 0, 1]]. The null direction of
    J+ is the unicycle's, (-sin, cos, 0, 0): heave is decoupled from it."""

    state_names = ("x", "y", "z", "heading")
    angular = (False, False, False, True)
    measures = (
        Measure("position", (0, 1, 2), "m"),
        Measure("heading", (3,), "deg", float(np.rad2deg(1.0))),
    )

    @staticmethod
    def jacobian(x: np.ndarray) -> np.ndarray:
        """J(x) (B, 4, 3): the unicycle's in (x, y, heading), heave moving z alone."""
        J = np.zeros((len(x), 4, 3))
        J[:, 0, 0] = np.cos(x[:, 3])
        J[:, 1, 0] = np.sin(x[:, 3])
        J[:, 2, 1] = 1.0
        J[:, 3, 2] = 1.0
        return J
