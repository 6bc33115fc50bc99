"""Velocity servos that keep their joints' ranges by their commands, not by the stops.

A servo heading for its joint's stop may move at most at the speed from which it can still
stop before it (`ServoStops.narrow`; the rollout scales the whole command into
`System.control_range`, keeping its direction). The rule is a braking distance, measured
from the model's own servo: at speed v the joint goes on for a reaction time T, then brakes
at a,

    d(v) = v T + v^2 / (2 a),     so     v_max(d) = 2 d / (T + sqrt(T^2 + 2 d / a)),

with a the servo's torque at rest (its stall torque, the least it gives braking: back-EMF
adds to it) over the joint's inertia with armature, and T = REACTION_LAGS speed-loop time
constants (that inertia over the loop's gain), both read from the model at its reference
pose. Far from the stop the servo brakes at the deceleration it has; near it, v_max = d / T,
an exponential approach that the speed loop follows without overshoot (REACTION_LAGS), so
the joint comes to rest at the stop's edge (docs/method.md, "The
tailed robot's joint ranges", gives the measured braking and what the rule buys; tests in
tests/test_tailed_robot.py). Past a stop (pushed there) the same rule, d < 0, brings the
joint back in at |d| / T. The tailed robot's tail and the floating arm's joints use it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from nsa.core.compiled import jit
from nsa.core.errors import SpecError
from nsa.core.gl import import_mujoco
from nsa.systems.actuators import ForceEnvelope, servo_gains

mujoco = import_mujoco()

# A first-order speed loop (time constant tau) following v = d / T approaches a stop with
# damping sqrt(T / tau) / 2: critical at T = 4 tau. Stepped (a command per 1 ms step on the
# tail's 5 ms loop) it overshoots there by 1e-6 deg; at 5 tau (damping 1.1) it does not
# (tests/test_tailed_robot.py).
REACTION_LAGS = 5.0
# The range barrier W = sum_j w(z_j), z_j in (-1, 1) a joint's position across its range:
# zero within RANGE_MARGIN of the middle (as a fraction of the half-range), where commands
# move freely, and w = (|z| - a)^2 / (1 - |z|) beyond, which meets zero with zero slope
# and grows without bound at the stops. Past a stop (pushed there) its slope is held at
# that of z = BARRIER_CAP, large and finite.
RANGE_MARGIN = 0.5
BARRIER_CAP = 0.999


@jit
def barrier_slope(z):
    """dw/dz of the range barrier at normalised joint positions z (a number, or an array
    elementwise)."""
    a = np.minimum(np.abs(z), BARRIER_CAP)
    d = np.maximum(a - RANGE_MARGIN, 0.0)
    return np.sign(z) * (2.0 * d * (1.0 - a) + d * d) / (1.0 - a) ** 2


@jit
def stopping_speed(distance, reaction, brake):
    """v_max(d) = 2 d / (T + sqrt(T^2 + 2 d / a)): the speed from which a joint that reacts
    after T s and then brakes at a rad/s^2 stops within `distance` of its stop; negative
    past it (d < 0: back in at |d| / T). Numbers or arrays alike, compiled; the momentum
    twin (nsa.systems.momentum_twin) calls it too."""
    ahead = np.maximum(distance, 0.0)
    return 2.0 * distance / (reaction + np.sqrt(reaction**2 + 2.0 * ahead / brake))


@jit
def _narrow_rows(ranges, q, actuators, gear, lo, hi, reaction, brake) -> None:
    """ServoStops.narrow, point by point. The lesser top and the greater bottom as numpy's
    vectorised minimum and maximum take them: a NaN kept, and of equal values (+0 and -0
    at a stop) the second."""
    for p in range(q.shape[0]):
        for j in range(len(actuators)):
            a = actuators[j]
            top = gear[j] * stopping_speed(hi[j] - q[p, j], reaction[j], brake[j])
            bottom = -gear[j] * stopping_speed(q[p, j] - lo[j], reaction[j], brake[j])
            high, low = ranges[p, a, 1], ranges[p, a, 0]
            ranges[p, a, 1] = high if (high < top or high != high) else top
            ranges[p, a, 0] = low if (low > bottom or low != low) else bottom


@jit
def _barrier_rows(q, lo, hi, out) -> None:
    """ServoStops.barrier, point by point."""
    for p in range(q.shape[0]):
        for j in range(q.shape[1]):
            half = (hi[j] - lo[j]) / 2
            out[p, j] = barrier_slope((q[p, j] - (lo[j] + hi[j]) / 2) / half) / half


@jit
def _at_stop_rows(qpos, adr, lo, hi, out) -> None:
    """ServoStops.at_stop, point by point."""
    for p in range(qpos.shape[0]):
        hit = False
        for j in range(len(adr)):
            q = qpos[p, adr[j]]
            hit |= q <= lo[j] or q >= hi[j]
        out[p] = hit


def servo_input_map(model: mujoco.MjModel, joints, who: str) -> np.ndarray:
    """The (nu, m) map from the inputs, the rates of the named `joints` in order, to the
    controls of velocity servos, one on each joint: ctrl_i = gear_i u_j. SpecError (one
    line, naming the system `who`) unless the actuators are exactly those servos."""
    driven = [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)]
    if sorted(driven) != sorted(joints):
        raise SpecError(
            f"{who}: the actuators must drive {', '.join(joints)}, one each; they drive "
            f"{', '.join(driven)}"
        )
    out = np.zeros((model.nu, len(joints)))
    out[np.arange(model.nu), [list(joints).index(j) for j in driven]] = model.actuator_gear[:, 0]
    return out


@dataclass(frozen=True)
class ServoStops:
    """The velocity servos `actuators` (indices) of limited joints: their joints' qpos
    addresses, ranges (k, 2) rad and the servos' gears, with each joint's braking: its
    deceleration `brake` (k,) rad/s^2 and reaction time `reaction` (k,) s."""

    actuators: np.ndarray
    qpos: np.ndarray
    range: np.ndarray
    gear: np.ndarray
    brake: np.ndarray
    reaction: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel, actuators) -> ServoStops:
        """For the named (or indexed) velocity servos of `model`, each on a limited hinge."""
        act = np.array([model.actuator(a).id for a in actuators])
        joints = model.actuator_trnid[act, 0]
        dof = model.jnt_dofadr[joints]
        gear = model.actuator_gear[act, 0].copy()
        d = mujoco.MjData(model)
        mujoco.mj_forward(model, d)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, d, M)
        inertia = M[dof, dof]  # the joint's own, the rest of the robot held
        at_rest = ForceEnvelope.of(model).at(np.zeros((1, model.nu)))[0, act]  # (k, 2)
        torque = np.abs(gear) * np.minimum(-at_rest[:, 0], at_rest[:, 1])
        lag = inertia / (servo_gains(model, act) * gear**2)
        return cls(
            act,
            model.jnt_qposadr[joints].copy(),
            model.jnt_range[joints].copy(),
            gear,
            torque / inertia,
            REACTION_LAGS * lag,
        )

    @functools.cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The lower and the upper stops (k,), each contiguous: read once, as every
        predicted state of a plan asks for them."""
        return np.ascontiguousarray(self.range[:, 0]), np.ascontiguousarray(self.range[:, 1])

    def stopping_speed(self, distance: np.ndarray) -> np.ndarray:
        """The speed (..., k) rad/s from which each joint stops within `distance` (..., k)
        rad of its stop (`stopping_speed`, with each joint's braking)."""
        return stopping_speed(distance, self.reaction, self.brake)

    def narrow(self, ranges: np.ndarray, q: np.ndarray) -> np.ndarray:
        """ranges (B, nu, 2), a writable copy of the actuators' ranges, narrowed in place and
        returned, at the joints' angles q (B, k): towards a stop at most at the speed it can
        stop from; past one (pushed there), back in."""
        q = np.asarray(q, dtype=float)
        lo, hi = self._bounds
        _narrow_rows(ranges, q, self.actuators, self.gear, lo, hi, self.reaction, self.brake)
        return ranges

    def barrier(self, q: np.ndarray) -> np.ndarray:
        """dW/dq (B, k) of the range barrier at the joints' angles q (B, k) (rad^-1)."""
        q = np.asarray(q, dtype=float)
        out = np.empty(q.shape)
        _barrier_rows(q, *self._bounds, out)
        return out

    def at_stop(self, qpos: np.ndarray) -> np.ndarray:
        """(B,) bool: a joint at or past a stop, where MuJoCo's limit constraint engages."""
        out = np.empty(len(qpos), dtype=bool)
        _at_stop_rows(qpos, self.qpos, *self._bounds, out)
        return out


class KeepsRanges:
    """The System methods of a robot whose velocity servos keep their joints' ranges by
    their commands: mix in before System and set `self.stops` (a ServoStops). The servos'
    ranges narrow near the stops (control_range), a joint at a stop is counted (at_stop),
    and the range barrier reaches the controllers in the inputs (range_barrier)."""

    stops: ServoStops

    def control_range(self, sim) -> np.ndarray:
        return self.stops.narrow(self.free_range(sim), sim.qpos[:, self.stops.qpos])

    def free_range(self, sim) -> np.ndarray:
        """The actuators' ranges (B, nu, 2) before the stops narrow them: a writable copy
        of the model's ctrlrange (System.control_range)."""
        return np.array(super().control_range(sim))

    def at_stop(self, sim) -> np.ndarray:
        return self.stops.at_stop(sim.qpos)

    def range_barrier(self, sim) -> np.ndarray:
        """dW/du (B, m): each servo's joint slope on the input that drives it."""
        return self.range_gradient(sim.qpos[:, self.stops.qpos])

    def range_gradient(self, q: np.ndarray) -> np.ndarray:
        """`range_barrier` at the servos' joint angles q (B, k)."""
        return self.stops.barrier(q) @ self._drives

    @functools.cached_property
    def _drives(self) -> np.ndarray:
        """(k, m): 1 where an input drives a servo's joint (read once: the planners ask
        at every predicted state)."""
        return (self.input_map[self.stops.actuators] != 0).astype(float)
