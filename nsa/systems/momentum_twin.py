"""A kinematic twin of a free-floating robot steered by two joints: its attitude under a
path of joint rates, from the momentum map alone, batched and compiled.

In flight the angular momentum L about the COM (world axes) is conserved, so the body-frame
angular velocity is (nsa.systems.momentum)

    w = I_c(q)^-1 R^T L + J_b(q) qdot,      J_b = -A_w^-1 A_s at R = 1,

which depends on the attitude R only through R^T L, and on the shape through the two
steering joints q. `MomentumTwin.of` tabulates I_c^-1 and J_b over the joints' ranges
(MuJoCo's own com quantities at every node, the other joints at the start's values) and
`MomentumTwin.run` integrates R and q along a path of joint-angle knots, each joint's rate
held within its servo's range and the stop rule (nsa.systems.stops) and changed at no more
than its braking deceleration: the paths a servo could follow. It is what the reachability planner
(nsa.reachability) searches over; tests/test_reachability.py checks it against MuJoCo.
`MomentumTwin.at` interpolates the tables at any joints' angles: the planners' model of the
tailed robot reads them there (nsa.systems.momentum_prediction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from nsa.core.compiled import jit
from nsa.core.gl import import_mujoco
from nsa.systems import so3
from nsa.systems.base import Batch
from nsa.systems.momentum import FreeAttitude, bind_fields, momentum_map
from nsa.systems.stops import stopping_speed

mujoco = import_mujoco()

NODES = 181  # per joint: 1 deg apart over a 180 deg range (interpolation errors ~1e-4)


@dataclass(frozen=True)
class MomentumTwin:
    """The tabulated momentum map over the two steering joints' ranges, their servos'
    speed ranges (2, 2) rad/s, and the stop rule's braking (2,) and reaction times (2,)."""

    lo: np.ndarray  # (2,) the joints' lower stops, rad
    spacing: np.ndarray  # (2,) node spacing, rad
    inertia_inv: np.ndarray  # (N, N, 3, 3) I_c(q)^-1, body axes
    jacobian: np.ndarray  # (N, N, 3, 2) J_b(q), body axes
    speed: np.ndarray  # (2, 2) each joint's rate range, rad/s
    hi: np.ndarray  # (2,) upper stops
    brake: np.ndarray
    reaction: np.ndarray
    clearance: np.ndarray  # (N, N) m, System.landing_clearance standing level; +inf: none

    @classmethod
    def of(cls, system, setup: np.ndarray, nodes: int = NODES) -> MomentumTwin:
        """For a system with a FreeAttitude `attitude`, ServoStops `stops` on its two
        steering joints and `set_state`, at the other joints of the start `setup` (one
        initial condition, internal units)."""
        attitude: FreeAttitude = system.attitude
        stops = system.stops
        lo, hi = stops.range.T
        grid = np.stack(
            np.meshgrid(*[np.linspace(lo[j], hi[j], nodes) for j in range(2)], indexing="ij"),
            axis=-1,
        ).reshape(-1, 2)
        model = system.model
        x0 = np.repeat(np.atleast_2d(setup), len(grid), axis=0)
        x0[:, : system.n] = 0.0  # level: body axes are world axes
        height = list(system.setup_names).index("height") + system.n
        x0[:, height] = 0.0  # standing on the floor: where a landing's clearance counts
        batch = placed(system, x0)
        batch.qpos[:, stops.qpos] = grid
        batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
        body_jacobian, inertia_inv = attitude.body_maps(batch)
        clearance = system.landing_clearance(batch)
        if list(attitude.qpos) != list(stops.qpos):
            raise ValueError(f"{system.name}: the steering joints and the servos differ in order")
        shape = (nodes, nodes)
        speed = model.actuator_ctrlrange[stops.actuators] / stops.gear[:, None]
        return cls(
            lo.copy(),
            (hi - lo) / (nodes - 1),
            inertia_inv.reshape(*shape, 3, 3),
            body_jacobian.reshape(*shape, 3, 2),
            np.sort(speed, axis=1),
            hi.copy(),
            stops.brake.copy(),
            stops.reaction.copy(),
            np.full(shape, np.inf) if clearance is None else np.array(clearance).reshape(shape),
        )

    def at(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_b (N, 3, 2) and I_c^-1 (N, 3, 3) at the joints q (N, 2), bilinear in the
        tables (held at their edges beyond the ranges)."""
        body_jacobian, inertia_inv = np.empty((len(q), 3, 2)), np.empty((len(q), 3, 3))
        _interpolated(
            np.ascontiguousarray(q, dtype=float), self.lo, self.spacing, self.jacobian,
            self.inertia_inv, body_jacobian, inertia_inv,
        )  # fmt: skip
        return body_jacobian, inertia_inv

    def run(
        self,
        quat: np.ndarray,
        q: np.ndarray,
        momentum: np.ndarray,
        knots: np.ndarray,
        steps: np.ndarray,
        dt: float,
        target: np.ndarray,
        record: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Integrate P paths, each for its own number of `steps` (P,) of `dt`: attitude
        quaternions (P, 4) and joints (P, 2) from the start, angular momentum (P, 3) world
        axes, and the joints' path through `knots` (P, K, 2) rad, each due at the end of
        one of K equal parts of the path's steps, followed as fast as the servos allow.
        Returns the angle (rad) to the `target` quaternion (4,) at each path's end, that
        error as a rotation vector (P, 3), log(R^T T) in body axes, the landing clearance
        (P,) m of the joints' end pose (+inf where the system has none), and with `record`
        the joints' path (P, S + 1, 2) and rates (P, S, 2) over the longest path's S steps,
        held at rest after a shorter one's end."""
        P = len(quat)
        steps = np.broadcast_to(np.asarray(steps, dtype=np.int64), (P,)).copy()
        S = int(steps.max()) if P else 0
        final = np.zeros((P, 3))
        clear = np.full(P, np.inf)
        qs = np.zeros((P, S + 1, 2) if record else (1, 1, 2))
        us = np.zeros((P, S, 2) if record else (1, 1, 2))
        cost = np.zeros(P)
        _run(
            np.ascontiguousarray(quat, dtype=float),
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(momentum, dtype=float),
            np.ascontiguousarray(knots, dtype=float),
            steps,
            dt,
            np.asarray(target, dtype=float),
            self.lo,
            self.hi,
            self.spacing,
            self.inertia_inv,
            self.jacobian,
            self.speed,
            self.brake,
            self.reaction,
            self.clearance,
            bool(np.isfinite(self.clearance).all()),
            record,
            cost,
            final,
            clear,
            qs,
            us,
        )
        return cost, final, clear, (qs if record else None), (us if record else None)


def placed(system, x0: np.ndarray):
    """A Batch of the starts x0 (B, n + setup), at the position stage, with the com
    quantities (nsa.systems.momentum) and each subtree's COM filled."""
    batch = Batch(system.model, len(x0), nthread=0)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    bind_fields(batch)
    batch.bind("subtree_com")
    system.set_state(batch, x0)
    batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
    return batch


def start_momentum(system, x0: np.ndarray) -> np.ndarray:
    """The angular momentum (B, 3) about the COM, world axes, of each start x0."""
    batch = placed(system, x0)
    A_w, A_s = momentum_map(batch, system.attitude.layout)
    qvel = batch.qvel
    root = system.attitude.dof_root
    w = qvel[:, root + 3 : root + 6]
    qdot = qvel[:, system.attitude.layout.shape]
    return np.einsum("bij,bj->bi", A_w, w) + np.einsum("bij,bj->bi", A_s, qdot)


def start_quat(x0: np.ndarray) -> np.ndarray:
    """The attitude quaternions (B, 4) of rotation-vector states x0[:, :3]."""
    return so3.rotvec_to_quat(np.atleast_2d(x0)[:, :3])


@jit(inline="always")
def _qmul(a, b, out):
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@jit(inline="always")
def _node(q, ahead, u, lo, spacing, nodes):
    """The tables' cell (i0, i1) and the fractions (f0, f1) across it at q + ahead u; the
    first cell at a NaN joint (a planner's sample gone wrong), whose table index would
    otherwise be undefined and read outside the tables."""
    s0 = _into_table((q[0] + ahead * u[0] - lo[0]) / spacing[0], nodes)
    s1 = _into_table((q[1] + ahead * u[1] - lo[1]) / spacing[1], nodes)
    return int(s0), int(s1), s0 - int(s0), s1 - int(s1)


@jit(inline="always")
def _into_table(s, nodes):
    """A position s across the tables' nodes held within them: 0 below (and at NaN), just
    short of the last node above."""
    return min(s, nodes - 1.000001) if s > 0.0 else 0.0


@jit
def _interpolated(q, lo, spacing, jacobian, inertia_inv, body_jacobian, body_inertia_inv):
    """MomentumTwin.at: each row of q's cell in the tables, weighted bilinearly."""
    nodes = jacobian.shape[0]
    for p in range(len(q)):
        i0, i1, f0, f1 = _node(q[p], 0.0, q[p], lo, spacing, nodes)
        body_jacobian[p] = 0.0
        body_inertia_inv[p] = 0.0
        for di in range(2):  # the corners in numpy's order: (0, 0), (0, 1), (1, 0), (1, 1)
            for dj in range(2):
                weight = (f0 if di else 1 - f0) * (f1 if dj else 1 - f1)
                a, b = i0 + di, i1 + dj
                for r in range(3):
                    for c in range(2):
                        body_jacobian[p, r, c] += weight * jacobian[a, b, r, c]
                    for c in range(3):
                        body_inertia_inv[p, r, c] += weight * inertia_inv[a, b, r, c]


@jit(parallel=True)
def _run(
    quat, q0, momentum, knots, steps, dt, target, lo, hi, spacing, inertia_inv, jacobian,
    speed, brake, reaction, clearance, has_clearance, record, cost, final, clear, qs, us,
):  # fmt: skip
    P, K = knots.shape[0], knots.shape[1]
    nodes = jacobian.shape[0]
    for p in numba.prange(P):
        R = quat[p].copy()
        q = q0[p].copy()
        u = np.zeros(2)
        step_q = np.zeros(4)
        out = np.zeros(4)
        w = np.zeros(3)
        Lb = np.zeros(3)
        n = steps[p]
        if record:
            qs[p, 0] = q
        for k in range(n):
            knot = k * K // n  # towards the knot of this part, due at its end
            left = max((knot + 1) * n / K - k, 1.0) * dt
            for j in range(2):  # the servo: its range, the stop rule, its braking
                top = min(speed[j, 1], stopping_speed(hi[j] - q[j], reaction[j], brake[j]))
                bottom = max(speed[j, 0], -stopping_speed(q[j] - lo[j], reaction[j], brake[j]))
                want = min(max((knots[p, knot, j] - q[j]) / left, bottom), top)
                du = brake[j] * dt
                u[j] = min(max(want, u[j] - du), u[j] + du)
            i0, i1, f0, f1 = _node(q, 0.5 * dt, u, lo, spacing, nodes)  # at the midpoint
            so3.rotate_back(R, momentum[p], Lb)  # body-frame L: R^T L
            for r in range(3):
                acc = 0.0
                for di in range(2):
                    for dj in range(2):
                        wgt = (f0 if di else 1 - f0) * (f1 if dj else 1 - f1)
                        Jn = jacobian[i0 + di, i1 + dj]
                        In = inertia_inv[i0 + di, i1 + dj]
                        acc += wgt * (
                            Jn[r, 0] * u[0] + Jn[r, 1] * u[1]
                            + In[r, 0] * Lb[0] + In[r, 1] * Lb[1] + In[r, 2] * Lb[2]
                        )  # fmt: skip
                w[r] = acc
            # R <- R exp(w dt), body frame
            turn = np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2) * dt
            half = 0.5 * turn
            sc = 0.5 * dt if turn < 1e-12 else np.sin(half) / turn * dt
            step_q[0] = np.cos(half)
            step_q[1] = w[0] * sc
            step_q[2] = w[1] * sc
            step_q[3] = w[2] * sc
            _qmul(R, step_q, out)
            norm = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
            for r in range(4):
                R[r] = out[r] / norm
            for j in range(2):
                q[j] += dt * u[j]
            if record:
                qs[p, k + 1] = q
                us[p, k] = u
        if record:
            for k in range(n + 1, qs.shape[1]):  # at rest after the path's end
                qs[p, k] = q
        if has_clearance:
            i0, i1, f0, f1 = _node(q, 0.0, u, lo, spacing, nodes)
            clear[p] = (
                (1 - f0) * (1 - f1) * clearance[i0, i1] + (1 - f0) * f1 * clearance[i0, i1 + 1]
                + f0 * (1 - f1) * clearance[i0 + 1, i1] + f0 * f1 * clearance[i0 + 1, i1 + 1]
            )  # fmt: skip
        # the error at the end: (s, v) = R^-1 T, its angle 2 atan2(|v|, |s|)
        s0 = R[0] * target[0] + R[1] * target[1] + R[2] * target[2] + R[3] * target[3]
        v1 = R[0] * target[1] - R[1] * target[0] - R[2] * target[3] + R[3] * target[2]
        v2 = R[0] * target[2] + R[1] * target[3] - R[2] * target[0] - R[3] * target[1]
        v3 = R[0] * target[3] - R[1] * target[2] + R[2] * target[1] - R[3] * target[0]
        sine = np.sqrt(v1 * v1 + v2 * v2 + v3 * v3)
        angle = 2.0 * np.arctan2(sine, abs(s0))
        scale = (angle / sine if sine > 1e-12 else 2.0) * (1.0 if s0 >= 0 else -1.0)
        final[p, 0] = scale * v1  # its rotation vector, the short way round
        final[p, 1] = scale * v2
        final[p, 2] = scale * v3
        cost[p] = angle
