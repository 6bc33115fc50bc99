"""What every unicycle-like system shares: a planar pose and the unicycle's kinematics.

State x = (x, y, heading); input u = (forward speed, yaw rate); xdot = f + J(heading) u with
J = [[cos, 0], [sin, 0], [0, 1]]. The wheeled unicycle and the underwater vehicle (whose
forward speed is through the water, and whose drift is the current) both are this.
DepthPose adds a depth z driven by a heave speed of its own, decoupled from the rest.
"""

from __future__ import annotations

import numpy as np

from nsa.core.compiled import jit
from nsa.systems.base import Measure, System


@jit
def pose_jacobian(x, J) -> None:
    """J (n, n - 1) of one pose x (n,) whose last component is the heading: the first
    input (forward speed) moves the position along the heading, each other input its
    own component (the yaw rate the heading, a heave speed the depth)."""
    n = len(x)
    J[:] = 0.0
    J[0, 0] = np.cos(x[n - 1])
    J[1, 0] = np.sin(x[n - 1])
    for i in range(2, n):
        J[i, i - 1] = 1.0


@jit
def pose_jacobians(x, J) -> None:
    """pose_jacobian of every pose x (B, n) into J (B, n, n - 1)."""
    for p in range(len(x)):
        pose_jacobian(x[p], J[p])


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
        """J(x) (B, n, n - 1) (pose_jacobian): the forward speed along the heading, the yaw
        rate turns it (and in DepthPose, the heave speed moves the depth)."""
        x = np.ascontiguousarray(x, dtype=float)
        J = np.empty((len(x), x.shape[1], x.shape[1] - 1))
        pose_jacobians(x, J)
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
