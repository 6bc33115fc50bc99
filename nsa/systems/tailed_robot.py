"""The tailed jumping robot, `models/tailed_robot.xml`: its body's attitude, steered in flight
by a 2-DoF tail.

State x: the body's attitude as a rotation vector phi (R = exp([phi]), world axes, the level
pose at phi = 0; degrees in files). Sound far from the goal: phi -> R is one-to-one for
angles below 180 deg, and check_state refuses starts at or beyond it; singular at 180 deg,
where phi and -phi are one half-turn and the coordinates jump. Near the goal (the level
target at phi = 0 of both benchmarks) it is the SO(3) error itself: e = log(R^T R_d) = -phi,
so xdot = -edot exactly and the controllers' Lyapunov argument holds as on a vector space.
For a tilted target the error is still the exact SO(3) one (`error`), but J is then the
rate of phi, not of e: right to first order near the target only.

Input u: the two tail joint rates (rad/s), the velocity servos' set-points. J comes from the
conservation of angular momentum about the COM (nsa.systems.momentum): the body-frame angular
velocity is w = J_b qdot_tail + w_drift, J_b = -A_w^-1 A_tail, and phidot = J_r^-1(phi) w.
The drift f = J_r^-1 w_drift is the body rate the tail does not make: the momentum the robot
carries (a take-off spin) and the leg's motion, read from the state as w - J_b qdot_tail.

Setup components (degrees for angles, m, m/s, deg/s): the tail's pitch and yaw, the leg's
compression, the height of the foot's sole above the floor, the body's upward speed (a
jump's take-off) and its initial angular velocity (world axes; the robot turns as one rigid
body, so it carries that momentum).

The tail's joint ranges are kept by the commands, not by the stops: `control_range` lets a
tail servo move towards a stop at most at the speed from which it can brake before it
(nsa.systems.stops), so a joint slows to rest as it nears its stop (the rollout scales the
whole command into that range, keeping its direction). `at_stop` counts the steps a tail
joint still sits at a stop.

A run of a jump is scored at touchdown (`scored`): the first contact with the floor while
the robot falls; one whose tail touches the floor there has failed (`scored_failure`).
"""

from __future__ import annotations

import functools

import numpy as np

from nsa.core.errors import SpecError
from nsa.systems import so3
from nsa.systems.base import Drawing, Measure
from nsa.systems.floating import FloatingBase
from nsa.systems.momentum_twin import MomentumTwin
from nsa.systems.stops import ServoStops

TAIL = ("tail_pitch", "tail_yaw")
# Touchdown: contact while the robot falls faster than from a 1 cm drop, sqrt(2 g 0.01), so
# that the stance of the take-off (rising, or at rest) never counts.
LANDING_DROP = 0.01  # m
TAIL_TOUCHED = "the tail touched the floor at touchdown"


class TailedRobot(FloatingBase):
    name = "tailed_robot"
    state_names = ("rx", "ry", "rz")
    angular = (True, True, True)
    setup_names = (
        "tail_pitch", "tail_yaw", "leg", "height", "climb", "spin_x", "spin_y", "spin_z"
    )  # fmt: skip
    setup_angular = (True, True, False, False, False, True, True, True)  # deg, deg/s in files
    input_names = ("tail_pitch_rate", "tail_yaw_rate")
    measures = (Measure("orientation", (0, 1, 2), "deg", float(np.rad2deg(1.0))),)
    drawing = Drawing("body", camera="track")
    base_body, servo_joints = "body", TAIL
    required = {
        "body": ("body", "leg", "yoke", "tail"),
        "joint": ("root", "leg", *TAIL),
        "geom": ("foot", "tip"),
        "actuator": TAIL,
    }

    def __init__(self, model=None, params=None):
        super().__init__(model, params)
        m = self.model
        self._tail_qpos = np.array([int(m.joint(j).qposadr[0]) for j in TAIL])
        self._leg_qpos = int(m.joint("leg").qposadr[0])
        self.tail_range = np.array([m.joint(j).range for j in TAIL])  # (2, 2) rad
        self.leg_range = m.joint("leg").range.copy()
        # The tail's ranges kept by slowing its servos near the stops (nsa.systems.stops).
        self.stops = ServoStops.of(m, range(m.nu))
        # The foot's sole, in the body frame with the leg extended, and the leg's axis.
        leg = m.body("leg")
        foot = m.geom("foot")
        self._sole = leg.pos + foot.pos - np.array([0.0, 0.0, foot.size[2]])
        self._leg_axis = m.joint("leg").axis.copy()
        self.landing_speed = float(np.sqrt(2 * np.linalg.norm(m.opt.gravity) * LANDING_DROP))
        self._tip = m.geom("tip").id
        self._tip_radius = float(m.geom_size[self._tip, 0])

    # --- the control state -------------------------------------------------------------
    def momentum_source(self, sim) -> MomentumTwin:
        """The momentum twin's tables (the leg at rest), which the reachability ceiling
        searches on too: one bilinear read per predicted state, where the probe runs a
        position stage."""
        return self.twin

    @functools.cached_property
    def twin(self) -> MomentumTwin:
        """The momentum twin at the model's reference pose, tabulated once per system."""
        return MomentumTwin.of(self, np.zeros(self.n + len(self.setup_names)))

    def error(self, target: np.ndarray, x: np.ndarray) -> np.ndarray:
        """e = log(R(x)^T R(target)), a rotation vector: |e| is the angle to the target.
        A target given as a whole initial condition counts by its attitude."""
        return so3.error(np.asarray(target, dtype=float)[..., : self.n], x)

    def scored(self, sim) -> np.ndarray:
        """Touchdown: a contact (the robot's geoms touch only the floor) while falling."""
        falling = sim.qvel[:, self._dof_root + 2] < -self.landing_speed
        return (np.asarray(sim.ncon).reshape(-1) > 0) & falling

    def time_to_score(self, sim) -> np.ndarray:
        """The time until the foot's sole, falling ballistically from its height and the
        body's vertical speed now, reaches the floor: the touchdown (the leg's and the
        attitude's motion over the flight neglected). From a jump's take-off, 2 v / g."""
        R = so3.quat_to_mat(sim.qpos[:, self._qpos_root + 3 : self._qpos_root + 7])
        leg = sim.qpos[:, self._leg_qpos]
        sole = self._sole + leg[:, None] * self._leg_axis
        height = sim.qpos[:, self._qpos_root + 2] + np.einsum("bj,bj->b", R[:, 2], sole)
        up, g = sim.qvel[:, self._dof_root + 2], float(np.linalg.norm(self.model.opt.gravity))
        return (up + np.sqrt(up**2 + 2 * g * np.maximum(height, 0.0))) / g

    def scored_failure(self, sim) -> np.ndarray:
        """Landed on the tail: its tip at or below the floor."""
        return np.where(self.landing_clearance(sim) <= 0.0, TAIL_TOUCHED, "")

    def landing_clearance(self, sim) -> np.ndarray:
        """The height of the tail tip's lowest point (the tail's, whenever it hangs below
        the body)."""
        return sim.geom_xpos[:, self._tip, 2] - self._tip_radius

    # --- initial conditions -------------------------------------------------------------
    def setup(self, x0: np.ndarray) -> np.ndarray:
        """The setup components (B, 8) of x0, zeros where x0 gives the attitude alone."""
        x0 = np.atleast_2d(x0)
        if x0.shape[1] == self.n:
            return np.zeros((len(x0), len(self.setup_names)))
        return x0[:, self.n :]

    def set_state(self, sim, x0: np.ndarray) -> None:
        self.bind(sim, "ncon", "geom_xpos")
        x0 = np.atleast_2d(x0)
        s = self.setup(x0)
        quat = so3.rotvec_to_quat(x0[:, :3])
        R = so3.quat_to_mat(quat)
        q = sim.qpos
        q[:, self._tail_qpos] = s[:, 0:2]
        q[:, self._leg_qpos] = s[:, 2]
        # The body placed so that the sole's centre is `height` above the floor.
        sole = self._sole + s[:, 2:3] * self._leg_axis
        q[:, self._qpos_root : self._qpos_root + 3] = 0.0
        q[:, self._qpos_root + 2] = s[:, 3] - np.einsum("bj,bj->b", R[:, 2], sole)
        q[:, self._qpos_root + 3 : self._qpos_root + 7] = quat
        v = sim.qvel
        v[:] = 0.0
        v[:, self._dof_root + 2] = s[:, 4]  # climbing (world z)
        # The whole robot turning at spin (world axes): the free joint's w is in body axes.
        v[:, self._dof_root + 3 : self._dof_root + 6] = np.einsum("bji,bj->bi", R, s[:, 5:8])

    def check_state(self, x: np.ndarray, what: str) -> None:
        super().check_state(x, what)
        x = np.atleast_2d(x)
        if x.shape[1] == self.n:
            return
        s = x[:, self.n :]
        self.check_ranges(s[:, :2], TAIL, self.tail_range, what)
        lo, hi = self.leg_range
        if ((s[:, 2] < lo) | (s[:, 2] > hi)).any():
            raise SpecError(f"{self.name}: every {what} needs leg within [{lo}, {hi}] m")
        if (s[:, 3] < 0).any():
            raise SpecError(f"{self.name}: every {what} needs height >= 0 m")
