"""The planners' model of a free-floating robot steered by two joints (the tailed robot): its
attitude under the joints' rates, from the momentum twin's tables, batched over the points
and samples of a plan (nsa.control.mpc).

In flight the angular momentum L about the COM (world axes) is conserved, so the body rate
is (nsa.systems.momentum)

    w = J_b(q) u + I_c(q)^-1 R^T L,

with q the steering joints' angles and u their rates. A plan state is (R, q, L): J and the
drift at a predicted state are those of its joints, which is what lets a plan see how
moving the tail changes J, where a memoryless law sees J now only. I_c^-1 and J_b are
interpolated in the momentum twin's tables (nsa.systems.momentum_twin: MuJoCo's own com
quantities at 1 deg nodes over the joints' ranges, the other shape joints, the leg, at the
model's reference pose).

What the model starts from is what the controller measures: the error e gives R, the drift
f = J_r^-1(phi) I_c^-1 R^T L gives L, and the joints' angles are read from their servos'
encoders (the simulation's qpos) when the plan starts. The joints follow their rates at once
(the servos' speed loop, 5 ms, is not modelled), and their limits move with q: towards a
stop a joint may move only at the stop rule's speed (nsa.systems.stops), which the planner
keeps at every predicted state (`limits`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from nsa.control.base import InputLimits
from nsa.linalg import bmv, solve
from nsa.systems import so3
from nsa.systems.prediction import PlantModel


class FloatingState(NamedTuple):
    """Predicted attitudes (N, 4), the steering joints' angles q (N, 2), the angular
    momentum (N, 3) about the COM in world axes and the actuators' ranges before the stops
    narrow them (N, nu, 2); and what follows from them, computed once per state: the
    rotation vectors phi (N, 3), J_b (N, 3, 2) and the body rate the joints do not make
    (N, 3) from the tables at q, and the controller's J (N, 3, 2) and drift f (N, 3)."""

    quat: np.ndarray
    q: np.ndarray
    momentum: np.ndarray
    free: np.ndarray
    phi: np.ndarray
    body_jacobian: np.ndarray
    body_drift: np.ndarray
    jacobian: np.ndarray
    drift: np.ndarray


class MomentumKinematics(PlantModel):
    """The model of a FloatingBase with two steering joints, from its MomentumTwin `twin`,
    of the points of `sim` towards `target`, commanding every `period` seconds."""

    limits_vary = True  # a joint nearing its stop narrows its servo's range

    def __init__(self, system, twin, sim, target: np.ndarray, period: float):
        super().__init__(system, sim, target, period)
        self.twin = twin
        nodes = twin.jacobian.shape[0]
        # one row per node: J_b's 6 entries, then I_c^-1's 9, for one gather per corner
        self._table = np.concatenate(
            [twin.jacobian.reshape(nodes * nodes, 6), twin.inertia_inv.reshape(nodes * nodes, 9)],
            axis=1,
        )

    def _tables(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_b (N, 3, 2) and I_c^-1 (N, 3, 3) at the joints q (N, 2), bilinear in the
        tables (held at their edges beyond the ranges, as the twin's)."""
        twin, nodes = self.twin, self.twin.jacobian.shape[0]
        scaled = np.clip((q - twin.lo) / twin.spacing, 0.0, nodes - 1.000001)
        cell = scaled.astype(np.int64)
        frac = scaled - cell
        at = cell[:, 0] * nodes + cell[:, 1]
        f0, f1 = frac[:, :1], frac[:, 1:]
        rows = (
            (1 - f0) * (1 - f1) * self._table[at]
            + (1 - f0) * f1 * self._table[at + 1]
            + f0 * (1 - f1) * self._table[at + nodes]
            + f0 * f1 * self._table[at + nodes + 1]
        )
        return rows[:, :6].reshape(-1, 3, 2), rows[:, 6:].reshape(-1, 3, 3)

    def _state(self, quat, q, momentum, free) -> FloatingState:
        body_jacobian, inertia_inv = self._tables(q)
        body_momentum = np.einsum("nji,nj->ni", so3.quat_to_mat(quat), momentum)  # R^T L
        body_drift = bmv(inertia_inv, body_momentum)
        phi = so3.quat_to_rotvec(quat)
        to_rate = so3.right_jacobian_inv(phi)
        return FloatingState(
            quat, q, momentum, free, phi, body_jacobian, body_drift,
            to_rate @ body_jacobian, bmv(to_rate, body_drift),
        )  # fmt: skip

    def start(self, e: np.ndarray, f: np.ndarray, copies: int) -> FloatingState:
        """`copies` plan states per point (point-major) from the error e (B, 3), the drift
        f (B, 3) and the joints' angles the encoders read now."""
        q = self.sim.qpos[:, self.system.stops.qpos]
        if len(q) != len(e):
            raise ValueError(f"the model has {len(q)} points, the plan {len(e)}")
        # e = log(R^T R_d), so R = R_d exp(-e)
        quat = so3.quat_mul(
            np.broadcast_to(so3.rotvec_to_quat(self.target), (len(e), 4)), so3.rotvec_to_quat(-e)
        )
        body_jacobian, inertia_inv = self._tables(q)
        phi = so3.quat_to_rotvec(quat)
        body_drift = solve.batch(so3.right_jacobian_inv(phi), f[..., None])[..., 0]
        body_momentum = solve.batch(inertia_inv, body_drift[..., None])[..., 0]  # I_c w
        momentum = bmv(so3.quat_to_mat(quat), body_momentum)
        s = self._state(quat, q, momentum, self.system.free_range(self.sim))
        return FloatingState(*(np.repeat(a, copies, axis=0) for a in s))

    def state(self, s: FloatingState) -> np.ndarray:
        return s.phi

    def error(self, s: FloatingState) -> np.ndarray:
        return self.system.error(self.target, s.phi)

    def jacobian(self, s: FloatingState) -> np.ndarray:
        return s.jacobian

    def drift(self, s: FloatingState) -> np.ndarray:
        return s.drift

    def limits(self, s: FloatingState, now: InputLimits) -> InputLimits:
        """The limits at the predicted joints: `now`'s map from inputs to controls, the
        servos' ranges narrowed by the stop rule at s.q, and the range barrier's gradient
        there (System.control_range and range_barrier at a predicted state)."""
        ranges = self.system.stops.narrow(s.free.copy(), s.q)
        return InputLimits(
            now.G, now.c, ranges[..., 0], ranges[..., 1], self.system.range_gradient(s.q)
        )

    def advance(self, s: FloatingState, J: np.ndarray, u: np.ndarray, h: float) -> FloatingState:
        """h seconds under the joints' rates u (N, 2): R turns at the body rate w (R <- R
        exp([w] h)), the joints move at u. J (that of phi) is not needed: w comes from the
        tables."""
        w = bmv(s.body_jacobian, u) + s.body_drift
        quat = so3.quat_mul(s.quat, so3.rotvec_to_quat(w * h))
        quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
        return self._state(quat, s.q + h * u, s.momentum, s.free)
