"""The planners' model of a free-floating robot steered by its joints (the tailed robot, the
floating arm): its attitude under the joints' rates, batched over the points and samples of
a plan (nsa.control.mpc).

In flight the angular momentum L about the COM (world axes) is conserved, so the body rate
is (nsa.systems.momentum)

    w = J_b(q) u + I_c(q)^-1 R^T L,

with q the steering joints' angles and u their rates. A plan state is (R, q, L): J and the
drift at a predicted state are those of its joints, which is what lets a plan see how
moving the joints changes J, where a memoryless law sees J now only. J_b and I_c^-1 at q
come from a `source`: MuJoCo's own com quantities at a position stage per predicted state
(`MomentumProbe`, exact, any number of joints), or the momentum twin's tables over two joints
(nsa.systems.momentum_twin, the tailed robot's), interpolated in them. Both hold the
robot's other joints (the tailed robot's leg) at the model's reference pose. The system
turns (phi, its J and drift, q) into its control state (FloatingBase.control_state: the
floating arm's state carries its arm's angles too).

What the model starts from is what the controller measures: the attitude's error e[:3]
gives R, the drift f[:3] = J_r^-1(phi) I_c^-1 R^T L gives L, and the joints' angles are
read from their servos' encoders (the simulation's qpos) when the plan starts. The joints
follow their rates at once (the servos' speed loops are not modelled), and their limits
move with q: towards a stop a joint may move only at the stop rule's speed
(nsa.systems.stops), which the planner keeps at every predicted state (`limits`).

The maths of a predicted state (R^T L, J_r^-1 and the products, the quaternion's step) is
written per point and compiled, as the control laws are: a plan asks for it at every Euler
step of every knot, over one robot's few samples on board, where numpy's cost per call,
not the arithmetic, was most of a plan's time.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from nsa.control.base import InputLimits
from nsa.core.compiled import jit, scratch
from nsa.core.gl import import_mujoco
from nsa.core.linalg import bmv, solve
from nsa.systems import so3
from nsa.systems.base import Batch
from nsa.systems.momentum import bind_fields
from nsa.systems.prediction import PlantModel

mujoco = import_mujoco()


class MomentumProbe:
    """J_b (N, 3, k) and I_c^-1 (N, 3, 3) of `system` (a FloatingBase) at any steering
    joints' angles q (N, k), body axes: the robot placed level (body axes are world axes)
    with its other joints at the model's reference pose, and MuJoCo's position stage run
    there on `nthread` threads (one Batch per number of states asked, kept)."""

    def __init__(self, system, nthread: int):
        self.system, self.nthread = system, nthread
        self._batches: dict[int, object] = {}

    def at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        batch = self._batches.get(len(q))
        if batch is None:
            batch = Batch(self.system.model, len(q), nthread=self.nthread)
            batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
            bind_fields(batch)
            self._batches[len(q)] = batch
        attitude = self.system.attitude
        qpos = batch.qpos
        qpos[:] = self.system.model.qpos0
        qpos[:, attitude.qpos_root + 3 : attitude.qpos_root + 7] = (1.0, 0.0, 0.0, 0.0)
        qpos[:, attitude.qpos] = q
        batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
        return attitude.body_maps(batch)


class FloatingState(NamedTuple):
    """Predicted attitudes (N, 4), the steering joints' angles q (N, k), the angular
    momentum (N, 3) about the COM in world axes and the actuators' ranges before the stops
    narrow them (N, nu, 2); and what follows from them, computed once per state: J_b
    (N, 3, k) and the body rate the joints do not make (N, 3) at q, and the controller's
    state x (N, n), J (N, n, k) and drift f (N, n)."""

    quat: np.ndarray
    q: np.ndarray
    momentum: np.ndarray
    free: np.ndarray
    body_jacobian: np.ndarray
    body_drift: np.ndarray
    x: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray


class MomentumKinematics(PlantModel):
    """The model of a FloatingBase, J_b and I_c^-1 read from `source` (`at(q)`: a
    MomentumProbe or a MomentumTwin), of the points of `sim` towards `target`, commanding
    every `period` seconds, in an episode that `ends` then."""

    limits_vary = True  # a joint nearing its stop narrows its servo's range

    def __init__(self, system, source, sim, target, period: float, ends: float = np.inf):
        super().__init__(system, sim, target, period, ends)
        self.source = source
        # the stop rule's joints, as columns of q (a slice where they are all of them)
        columns = [list(system.attitude.qpos).index(a) for a in system.stops.qpos]
        every = columns == list(range(len(system.attitude.qpos)))
        self._stopped = slice(None) if every else np.array(columns)

    def _state(self, quat, q, momentum, free, maps=None) -> FloatingState:
        """The plan state at (quat, q, momentum, free); `maps`: J_b and I_c^-1 at q, if
        already read from the source."""
        body_jacobian, inertia_inv = self.source.at(q) if maps is None else maps
        N, k = body_jacobian.shape[0], body_jacobian.shape[2]
        body_drift, phi, f, J = (*np.empty((3, N, 3)), np.empty((N, 3, k)))
        _attitude_rates(
            quat, momentum, np.ascontiguousarray(body_jacobian),
            np.ascontiguousarray(inertia_inv), body_drift, phi, J, f,
        )  # fmt: skip
        x, J, f = self.system.control_state(phi, J, f, q)
        return FloatingState(quat, q, momentum, free, body_jacobian, body_drift, x, J, f)

    def start(self, e: np.ndarray, f: np.ndarray, copies: int) -> FloatingState:
        """`copies` plan states per point (point-major) from the error e (B, n), the drift
        f (B, n) and the joints' angles the encoders read now."""
        q = self.sim.qpos[:, self.system.attitude.qpos]
        if len(q) != len(e):
            raise ValueError(f"the model has {len(q)} points, the plan {len(e)}")
        # e = log(R^T R_d), so R = R_d exp(-e)
        target = so3.rotvec_to_quat(self.target[:3])
        quat = so3.quat_mul(np.broadcast_to(target, (len(e), 4)), so3.rotvec_to_quat(-e[:, :3]))
        maps = self.source.at(q)  # read once: the probe runs a position stage
        phi = so3.quat_to_rotvec(quat)
        body_drift = solve.batch(so3.right_jacobian_inv(phi), f[:, :3, None])[..., 0]
        body_momentum = solve.batch(maps[1], body_drift[..., None])[..., 0]  # I_c w
        momentum = bmv(so3.quat_to_mat(quat), body_momentum)
        s = self._state(quat, q, momentum, self.system.free_range(self.sim), maps)
        return FloatingState(*(np.repeat(a, copies, axis=0) for a in s))

    def state(self, s: FloatingState) -> np.ndarray:
        return s.x

    def error(self, s: FloatingState) -> np.ndarray:
        return self.system.error(self.target, s.x)

    def jacobian(self, s: FloatingState) -> np.ndarray:
        return s.jacobian

    def drift(self, s: FloatingState) -> np.ndarray:
        return s.drift

    def limits(self, s: FloatingState, now: InputLimits) -> InputLimits:
        """The limits at the predicted joints: `now`'s map from inputs to controls, the
        servos' ranges narrowed by the stop rule at s.q, and the range barrier's gradient
        there (System.control_range and range_barrier at a predicted state)."""
        q = s.q[:, self._stopped]
        ranges = self.system.stops.narrow(s.free.copy(), q)
        return InputLimits(
            now.G, now.c, ranges[..., 0], ranges[..., 1], self.system.range_gradient(q)
        )

    def advance(self, s: FloatingState, J: np.ndarray, u: np.ndarray, h: float) -> FloatingState:
        """h seconds under the joints' rates u (N, k): R turns at the body rate w (R <- R
        exp([w] h)), the joints move at u. J (the controller's) is not needed: w comes
        from J_b."""
        quat, q = np.empty_like(s.quat), np.empty_like(s.q)
        _advanced(s.quat, s.q, s.body_jacobian, s.body_drift, np.ascontiguousarray(u), h, quat, q)
        return self._state(quat, q, s.momentum, s.free)


@jit
def _attitude_point(quat, momentum, body_jacobian, inertia_inv, body_drift, phi, J, f) -> None:
    """At one predicted state: the body rate the joints do not make, I_c^-1 R^T L, into
    body_drift; the rotation vector phi; J = J_r^-1 J_b and f = J_r^-1 body_drift, with
    J_r^-1 = I + S/2 + c S S (so3.right_inv_parts)."""
    body_momentum, S, to_rate = scratch(3), scratch((3, 3)), scratch((3, 3))
    so3.rotate_back(quat, momentum, body_momentum)
    for r in range(3):
        body_drift[r] = 0.0
        for i in range(3):
            body_drift[r] += inertia_inv[r, i] * body_momentum[i]
    so3.to_rotvec(quat, phi)
    c = so3.right_inv_parts(phi, S)
    for r in range(3):
        for col in range(3):
            square = 0.0
            for i in range(3):
                square += S[r, i] * S[i, col]
            to_rate[r, col] = (1.0 if r == col else 0.0) + 0.5 * S[r, col] + c * square
    for r in range(3):
        for j in range(J.shape[1]):
            J[r, j] = 0.0
            for i in range(3):
                J[r, j] += to_rate[r, i] * body_jacobian[i, j]
        f[r] = 0.0
        for i in range(3):
            f[r] += to_rate[r, i] * body_drift[i]


@jit
def _attitude_rates(quat, momentum, body_jacobian, inertia_inv, body_drift, phi, J, f) -> None:
    """_attitude_point at every state."""
    for p in range(len(quat)):
        maps = body_jacobian[p], inertia_inv[p]
        _attitude_point(quat[p], momentum[p], *maps, body_drift[p], phi[p], J[p], f[p])


@jit
def _advanced(quat, q, body_jacobian, body_drift, u, h, quat_out, q_out) -> None:
    """MomentumKinematics.advance's motion at every state: the body rate w = J_b u + the
    drift turns the attitude over h (so3.turn), and the joints move at u."""
    w = np.empty(3)
    for p in range(len(quat)):
        for r in range(3):
            w[r] = body_drift[p, r]
            for j in range(u.shape[1]):
                w[r] += body_jacobian[p, r, j] * u[p, j]
        so3.turn(quat[p], w, h, quat_out[p])
        for j in range(u.shape[1]):
            q_out[p, j] = q[p, j] + h * u[p, j]
