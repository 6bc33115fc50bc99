"""What the free-floating systems share (the tailed robot, the floating arm): the base's
attitude, a rotation vector steered through conserved angular momentum by servo joints
(nsa.systems.momentum.FreeAttitude), one velocity servo per steering joint, the planners'
model of that attitude (nsa.systems.momentum_prediction), and the checks of the attitude
and of the joints' ranges."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from nsa.core.errors import SpecError
from nsa.core.gl import import_mujoco
from nsa.systems.base import Observation, OneData, System
from nsa.systems.momentum import FreeAttitude, bind_fields
from nsa.systems.momentum_prediction import MomentumKinematics, MomentumProbe
from nsa.systems.stops import KeepsRanges, servo_input_map

mujoco = import_mujoco()


class FloatingBase(KeepsRanges, System):
    """A System whose control state begins with the rotation vector of `base_body` on the
    free joint "root", and whose inputs are the rates of `servo_joints`, in order, one
    velocity servo each (servo_input_map)."""

    base_body: ClassVar[str]
    servo_joints: ClassVar[tuple[str, ...]]
    # The momentum map reads cdof and cinert (the tailed robot its contacts too): the
    # position stage at the new state after each step.
    observe_stage = int(mujoco.mjtStage.mjSTAGE_POS)

    def __init__(self, model=None, params=None):
        super().__init__(model, params)
        m = self.model
        self.attitude = FreeAttitude.of(m, self.base_body, "root", self.servo_joints)
        self.layout = self.attitude.layout
        self._qpos_root, self._dof_root = self.attitude.qpos_root, self.attitude.dof_root
        self._map = servo_input_map(m, self.servo_joints, self.name)

    @property
    def input_map(self) -> np.ndarray:
        return self._map

    predicts = True  # the planners' model: nsa.systems.momentum_prediction

    def observe(self, sim) -> Observation:
        phi, J, f = self.attitude.observe(sim)
        return self.control_state(phi, J, f, sim.qpos[:, self.attitude.qpos])

    def control_state(self, phi, J, f, q) -> Observation:
        """The control state x, its J and drift f from the base's rotation vector phi (B, 3),
        the attitude's J (B, 3, m) and drift (B, 3), and the steering joints' angles q
        (B, m): by default the attitude alone. Observed and predicted states alike."""
        return Observation(phi, J, f)

    def prediction(self, sim, target, period: float, ends: float = np.inf) -> MomentumKinematics:
        """The attitude under the joints' rates, J_b and I_c^-1 from `momentum_source`, the
        joints read from `sim` when a plan starts (nsa.systems.momentum_prediction)."""
        return MomentumKinematics(self, self.momentum_source(sim), sim, target, period, ends)

    def momentum_source(self, sim):
        """Where the model reads J_b and I_c^-1 at predicted joints: MuJoCo's position
        stage at each, on the threads of `sim` (MomentumProbe)."""
        return MomentumProbe(self, getattr(sim, "nthread", 1))

    def bind(self, sim, *fields: str) -> None:
        """Register with a Batch the fields the momentum map reads, and `fields`, so that its
        next call fills them (one MjData has them all)."""
        if not isinstance(sim, OneData):
            bind_fields(sim)
            for name in fields:
                sim.bind(name)

    def check_state(self, x: np.ndarray, what: str) -> None:
        super().check_state(x, what)
        angle = np.rad2deg(np.linalg.norm(np.atleast_2d(x)[:, :3], axis=1))
        if (angle >= 180.0).any():
            raise SpecError(
                f"{self.name}: every {what} needs an orientation angle below "
                f"180 deg (the rotation vector's range), got {angle.max():.1f} deg"
            )

    def check_ranges(self, values: np.ndarray, names, ranges: np.ndarray, what: str) -> None:
        """SpecError unless every column k of values (B, k) lies within its joint's range
        ranges[k] (rad), up to 1e-9."""
        for k, name in enumerate(names):
            lo, hi = ranges[k]
            if ((values[:, k] < lo - 1e-9) | (values[:, k] > hi + 1e-9)).any():
                raise SpecError(
                    f"{self.name}: every {what} needs {name} within "
                    f"[{np.rad2deg(lo):.0f}, {np.rad2deg(hi):.0f}] deg (the joint's range)"
                )
