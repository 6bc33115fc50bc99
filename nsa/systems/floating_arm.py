"""The free-floating space robot, `models/floating_arm.xml`: a satellite base with a 4-joint
arm and two reaction wheels, the seed's Example 1, a 7-state, 6-input system.

State x (7): the base's attitude as a rotation vector phi (R = exp([phi]), world axes; as
the tailed robot's, sound for angles below 180 deg, which check_state enforces), then the
arm's 4 joint angles (rad; degrees in files). Input u (6): the arm's 4 joint rates and the
2 wheels' rates (rad/s), the velocity servos' set-points.

J (7 x 6) from the conservation of angular momentum about the COM, through the same code as
the tailed robot (nsa.systems.momentum): the base's body-frame angular velocity is
w = J_b qdot + w_drift, J_b = -A_w^-1 A_s over the arm's and wheels' dofs, and
phidot = J_r^-1(phi) w; the arm rows are the identity on the arm's rates and zero for the
wheels. The wheels turn the base about its x and y axes only, so the null direction of J+
is the base's z axis coupled to the arm (mostly its shoulder yaw). The drift f is the body
rate the joints do not make (momentum the robot carries), read from the state as
w - J_b qdot; zero here, as every benchmark starts at rest.

The arm's joint ranges are kept by the commands (nsa.systems.stops, as the tailed robot's
tail); the wheels are unlimited but for their speed.
"""

from __future__ import annotations

import numpy as np

from nsa.systems import so3
from nsa.systems.base import Drawing, Measure, Observation
from nsa.systems.floating import FloatingBase
from nsa.systems.stops import ServoStops

ARM = ("shoulder_yaw", "shoulder_pitch", "elbow", "wrist")
WHEELS = ("wheel_x", "wheel_y")
INPUTS = ARM + WHEELS


class FloatingArm(FloatingBase):
    name = "floating_arm"
    state_names = ("rx", "ry", "rz", *ARM)
    angular = (True,) * 7  # degrees in files; the error below wraps none of them
    input_names = tuple(f"{j}_rate" for j in INPUTS)
    measures = (
        Measure("orientation", (0, 1, 2), "deg", float(np.rad2deg(1.0))),
        Measure("arm", (3, 4, 5, 6), "deg", float(np.rad2deg(1.0))),
    )
    # the plane: base yaw and shoulder yaw, the null direction's two main components
    drawing = Drawing("link4", plane=(2, 3), camera="track")
    base_body, servo_joints = "base", INPUTS
    required = {
        "body": ("base", "link1", "link2", "link3", "link4", *WHEELS),
        "joint": ("root", *INPUTS),
        "actuator": INPUTS,
    }

    def __init__(self, model=None, params=None):
        super().__init__(model, params)
        m = self.model
        self._arm_qpos = np.array([int(m.joint(j).qposadr[0]) for j in ARM])
        self.arm_range = np.array([m.joint(j).range for j in ARM])  # (4, 2) rad
        # The arm's servos: those whose input is an arm joint's rate (INPUTS = ARM + WHEELS).
        arm_actuators = np.flatnonzero(self._map[:, : len(ARM)].any(axis=1))
        self.stops = ServoStops.of(m, arm_actuators)

    # --- the control state -------------------------------------------------------------
    def control_state(self, phi, J, f, q) -> Observation:
        """x = (phi, the arm's angles); J's arm rows are the identity on the arm's rates,
        the drift's zero."""
        B = len(phi)
        full = np.zeros((B, 7, 6))
        full[:, :3] = J
        full[:, 3:, : len(ARM)] = np.eye(len(ARM))
        drift = np.zeros((B, 7))
        drift[:, :3] = f
        return Observation(np.concatenate([phi, q[:, : len(ARM)]], axis=1), full, drift)

    def error(self, target: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The attitude's SO(3) error, log(R(x)^T R(target)), then the arm's difference
        (unwrapped: the joints' ranges are narrower than a turn)."""
        target = np.broadcast_to(np.asarray(target, dtype=float)[..., : self.n], x.shape)
        return np.concatenate(
            [so3.error(target[..., :3], x[..., :3]), target[..., 3:] - x[..., 3:]], axis=-1
        )

    # --- initial conditions -------------------------------------------------------------
    def set_state(self, sim, x0: np.ndarray) -> None:
        """The base at the origin with attitude x0[:, :3], the arm at x0[:, 3:7], at rest
        (zero momentum), wheels at angle 0."""
        self.bind(sim)
        x0 = np.atleast_2d(x0)
        q = sim.qpos
        q[:] = 0.0
        q[:, self._qpos_root + 3 : self._qpos_root + 7] = so3.rotvec_to_quat(x0[:, :3])
        q[:, self._arm_qpos] = x0[:, 3:7]
        sim.qvel[:] = 0.0

    def check_state(self, x: np.ndarray, what: str) -> None:
        super().check_state(x, what)
        self.check_ranges(np.atleast_2d(x)[:, 3:7], ARM, self.arm_range, what)
