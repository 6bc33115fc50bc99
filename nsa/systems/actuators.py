"""What a model's actuators can give: their ranges, the force envelope at their speed now,
and the gain of their speed loops, read from the compiled model (the MJCF is the one
source of physical truth).

A DC motor (MuJoCo's `dcmotor`, a velocity servo when its input is "vel") drives its
terminal voltage v from its speed loop and clamps it at the controller's Vmax. Its torque
is (K / R) (v - K w) at speed w (MuJoCo's DC motor technical note, eq. 2), so the torque it
can give is the datasheet's torque-speed line: the stall torque K Vmax / R at rest, falling
to zero at the no-load speed Vmax / K, and more than stall when braking. An actuator is
saturated when its force sits on that envelope, not on a constant box.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nsa.core.compiled import jit
from nsa.core.gl import import_mujoco

mujoco = import_mujoco()

DCMOTOR = int(mujoco.mjtGain.mjGAIN_DCMOTOR)
# Where the compiled dcmotor keeps R, K, the speed loop's gain kd and its Vmax in
# actuator_gainprm (MuJoCo 4.0; tests/test_actuators.py checks the envelope they give
# against datasheets, and kd against the loop's measured gain).
RESISTANCE, MOTOR_CONSTANT, SPEED_GAIN, VMAX = 0, 1, 6, 7


def unlimited_free(limited: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """`ranges` (..., nu, 2) with +-inf for the actuators not `limited` (nu,)."""
    return np.where(limited[:, None], ranges, np.array([-np.inf, np.inf]))


def actuator_ranges(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The control and force ranges (nu, 2) of every actuator, +-inf where unlimited."""
    return (
        unlimited_free(model.actuator_ctrllimited, model.actuator_ctrlrange),
        unlimited_free(model.actuator_forcelimited, model.actuator_forcerange),
    )


@dataclass(frozen=True)
class ForceEnvelope:
    """The force range of every actuator at its present speed: its forcerange and, for
    the DC motors whose drive voltage is clamped (`motors`, with their K / R, K and Vmax,
    (k,) or (B, k) where swept per simulation), the torque-speed line within it."""

    forcerange: np.ndarray  # (nu, 2) or (B, nu, 2)
    motors: np.ndarray  # actuator indices
    gain: np.ndarray  # K / R of each motor, N m / V
    constant: np.ndarray  # K, V s / rad
    vmax: np.ndarray  # V
    rows_of: dict = field(default_factory=dict, compare=False, repr=False)  # per batch size

    @classmethod
    def of(
        cls,
        model: mujoco.MjModel,
        forcerange: np.ndarray | None = None,
        gainprm: np.ndarray | None = None,
    ) -> ForceEnvelope:
        """The envelope of `model`'s actuators, from its own actuator_forcerange and
        actuator_gainprm, or from each simulation's, (B, nu, 2) and (B, nu, 10), where a
        Batch sweeps them (Batch.expanded); +-inf where a force is unlimited."""
        own = model.actuator_forcerange if forcerange is None else forcerange
        forcerange = unlimited_free(model.actuator_forcelimited, own)
        prm = model.actuator_gainprm if gainprm is None else gainprm
        motors = np.flatnonzero(
            (model.actuator_gaintype == DCMOTOR) & (model.actuator_gainprm[:, VMAX] > 0)
        )
        R, K = prm[..., motors, RESISTANCE], prm[..., motors, MOTOR_CONSTANT]
        return cls(np.asarray(forcerange, dtype=float), motors, K / R, K, prm[..., motors, VMAX])

    @classmethod
    def unbounded(cls, nu: int) -> ForceEnvelope:
        """The envelope of `nu` actuators whose forces nothing bounds."""
        free = np.zeros(0)
        return cls(np.tile([-np.inf, np.inf], (nu, 1)), np.zeros(0, dtype=int), free, free, free)

    def at(self, velocity: np.ndarray) -> np.ndarray:
        """The bounds (B, nu, 2) of each actuator's force at its velocity (B, nu)."""
        bounds = np.empty((*velocity.shape, 2))
        _bounds_rows(np.asarray(velocity, dtype=float), *self.rows(len(velocity)), bounds)
        return bounds

    def rows(self, B: int) -> tuple:
        """The envelope per simulation, as the compiled loops take it (`motor_bounds`):
        forcerange (B, nu, 2), the motor slot of each actuator (-1: none) and the motors'
        K / R, K, Vmax (B, k); made once per batch size (a rollout asks every step)."""
        if B not in self.rows_of:
            self.rows_of[B] = self._make_rows(B)
        return self.rows_of[B]

    def _make_rows(self, B: int) -> tuple:
        nu = self.forcerange.shape[-2]
        slot = np.full(nu, -1)
        slot[self.motors] = np.arange(len(self.motors))
        k = len(self.motors)
        per_sim = [
            np.broadcast_to(np.asarray(a, dtype=float), (B, k))
            for a in (self.gain, self.constant, self.vmax)
        ]
        return (np.broadcast_to(self.forcerange, (B, nu, 2)), slot, *per_sim)


@jit
def motor_bounds(low, high, velocity, gain, constant, vmax) -> tuple:
    """A DC motor's force bounds at its velocity: its forcerange (low, high) within its
    torque-speed line, of K / R `gain`, K `constant` and Vmax. Scalars in, not the
    batch's arrays: a compiled helper that takes those costs more per call than this
    maths."""
    back_emf = constant * velocity
    return max(low, gain * (-vmax - back_emf)), min(high, gain * (vmax - back_emf))


@jit
def _bounds_rows(velocity, forcerange, slot, gain, constant, vmax, out) -> None:
    """out[p, i] <- actuator i's force bounds (low, high) in simulation p at its velocity:
    its forcerange, within the torque-speed line where it is a motor (`slot` >= 0)."""
    for p in range(velocity.shape[0]):
        for i in range(velocity.shape[1]):
            low, high = forcerange[p, i, 0], forcerange[p, i, 1]
            j = slot[i]
            if j >= 0:
                low, high = motor_bounds(
                    low, high, velocity[p, i], gain[p, j], constant[p, j], vmax[p, j]
                )
            out[p, i, 0], out[p, i, 1] = low, high


def servo_gains(model: mujoco.MjModel, actuators: np.ndarray) -> np.ndarray:
    """The speed-loop gain d(force)/d(ctrl) (N m s / rad for a hinge) of each velocity
    servo `actuators` (indices), at rest at the reference pose and inside its force
    envelope: kv of a `velocity` actuator, the controller's kd of a `dcmotor`. Measured on
    the model, so that every actuator type MuJoCo has reads alike."""
    d = mujoco.MjData(model)
    step = 1e-6  # rad/s: far inside every envelope, far above rounding
    d.ctrl[actuators] = step
    mujoco.mj_forward(model, d)
    return d.actuator_force[actuators] / step
