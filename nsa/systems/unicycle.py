"""The wheeled unicycle: a differential-drive robot, `models/unicycle.xml`.

State x = (x, y, heading) of the axle centre; input u = (v, omega), forward speed and yaw
rate. Driftless: xdot = J(heading) u with J = [[cos, 0], [sin, 0], [0, 1]]. The input maps
to wheel speeds through the wheel radius and track width, read from the compiled model.
"""

from __future__ import annotations

import numpy as np

from nsa.core.compiled import jit
from nsa.core.errors import SpecError
from nsa.systems.base import Drawing, Observation
from nsa.systems.planar import PlanarPose, pose_jacobian


@jit
def yaw_of_quat(w: float, x: float, y: float, z: float) -> float:
    """Heading (rotation about world z) of the unit quaternion (w, x, y, z), MuJoCo's order."""
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@jit
def observe_poses(qpos, root, x, J) -> None:
    """x (B, 3) and J (B, 3, 2) of every simulation's qpos (B, nq), whose free joint's
    position starts at `root`: the axle's (x, y) and its heading."""
    for p in range(len(qpos)):
        q = qpos[p, root : root + 7]
        x[p, 0], x[p, 1] = q[0], q[1]
        x[p, 2] = yaw_of_quat(q[3], q[4], q[5], q[6])
        pose_jacobian(x[p], J[p])


class Unicycle(PlanarPose):
    name = "unicycle"
    input_names = ("v", "omega")
    drawing = Drawing("chassis")
    required = {
        "body": ("chassis", "left_wheel", "right_wheel"),
        "joint": ("root", "left_wheel", "right_wheel"),
        "geom": ("left_wheel",),
    }

    def __init__(self, model=None, params=None):
        super().__init__(model, params)
        m = self.model
        left, right = m.body("left_wheel"), m.body("right_wheel")
        self.track = float(np.linalg.norm(left.pos - right.pos))
        self.wheel_radius = float(m.geom("left_wheel").size[0])
        self._root_qpos = int(m.joint("root").qposadr[0])
        # Row i of this matrix gives actuator i's wheel speed from (v, omega).
        rows = {"left_wheel": (1.0, -self.track / 2), "right_wheel": (1.0, self.track / 2)}
        driven = [m.joint(m.actuator_trnid[i, 0]).name for i in range(m.nu)]
        if sorted(driven) != sorted(rows):
            raise SpecError(
                f"{self.name}: the actuators must drive the joints left_wheel "
                f"and right_wheel, one each; they drive {', '.join(driven)}"
            )
        self._wheel_map = np.array([rows[j] for j in driven]) / self.wheel_radius

    def observe(self, sim) -> Observation:
        qpos = sim.qpos
        x, J = np.empty((len(qpos), 3)), np.empty((len(qpos), 3, 2))
        observe_poses(qpos, self._root_qpos, x, J)
        return Observation(x, J, np.zeros_like(x))

    @property
    def input_map(self) -> np.ndarray:
        """Wheel speeds (nu, 2) per unit (v, omega): through the wheel radius and track."""
        return self._wheel_map

    def set_state(self, sim, x0: np.ndarray) -> None:
        q = sim.qpos[:, self._root_qpos : self._root_qpos + 7]
        q[:, 0:2] = x0[:, 0:2]
        half = x0[:, 2] / 2
        q[:, 3] = np.cos(half)
        q[:, 4:6] = 0.0
        q[:, 6] = np.sin(half)
