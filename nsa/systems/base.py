"""The interface every benchmark system implements: a control-affine system in MuJoCo.

A system reads its control state out of a `mujoco.batch.Batch`, gives the Jacobian-like map
J(x) and the drift f(x) of `xdot = f(x) + J(x) u`, the error map `e = x_d (-) x`, and the
linear map from the controller's input u to the model's actuator controls. Everything is
batched: arrays carry a leading axis over the B simulations of the batch.

Physical constants (geometry, masses, limits) are read from the compiled model, never
repeated here: the MJCF is the one source of physical truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, NamedTuple

import mujoco
import numpy as np

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"


@dataclass(frozen=True)
class Measure:
    """A named norm of part of the error, with the unit it is reported in.

    `components` index the error vector; the measure is the Euclidean norm of those
    components times `scale` (e.g. rad -> deg), so tolerances read in `unit`.
    """

    name: str
    components: tuple[int, ...]
    unit: str
    scale: float = 1.0

    def of(self, e: np.ndarray) -> np.ndarray:
        return self.scale * np.linalg.norm(e[..., list(self.components)], axis=-1)


class Observation(NamedTuple):
    """What a controller sees at one step, batched: x (B,n), J (B,n,m), f (B,n)."""

    x: np.ndarray
    J: np.ndarray
    f: np.ndarray


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class single:
    """One MjData seen as a batch of one: `single(d).qpos` is `d.qpos[None]`, a live view."""

    def __init__(self, data: mujoco.MjData):
        self._data = data

    def __getattr__(self, name: str) -> np.ndarray:
        return getattr(self._data, name)[None]


class System:
    """Base class of a control-affine system simulated by one MJCF model.

    Subclasses set the class attributes and implement `observe`, `actuator_controls` and
    `set_state`; the error map wraps the components marked `angular`.
    """

    name: ClassVar[str]
    model_file: ClassVar[str]
    state_names: ClassVar[tuple[str, ...]]
    angular: ClassVar[tuple[bool, ...]]  # wrapped in the error; degrees in grid files
    input_names: ClassVar[tuple[str, ...]]
    measures: ClassVar[tuple[Measure, ...]]

    def __init__(self, model: mujoco.MjModel | None = None):
        self.model = model if model is not None else self.load_model()
        if self.model.nu == 0:
            raise ValueError(f"{self.name}: the model has no actuators")

    @classmethod
    def model_path(cls) -> Path:
        return MODELS_DIR / cls.model_file

    @classmethod
    def load_model(cls) -> mujoco.MjModel:
        return mujoco.MjModel.from_xml_path(str(cls.model_path()))

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    def observe(self, sim) -> Observation:
        """The state, J and f of every simulation of `sim`.

        `sim` is a `mujoco.batch.Batch`, or `single(data)` for one MjData: both give MjData
        fields as (B, ...) arrays by attribute.
        """
        raise NotImplementedError

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """J(x) (B, n, m) for systems whose J depends on the control state alone; the
        kinematic twin (nsa.kinematic) needs it. Others read J from the simulation."""
        raise NotImplementedError(f"{self.name}: J depends on more than the state")

    def error(self, target: np.ndarray, x: np.ndarray) -> np.ndarray:
        """e = x_d (-) x: the difference, with angular components wrapped."""
        e = np.asarray(target) - x
        angular = np.asarray(self.angular)
        e[..., angular] = wrap_angle(e[..., angular])
        return e

    def actuator_controls(self, u: np.ndarray) -> np.ndarray:
        """Actuator controls (B, nu) that realise the input u (B, m), before limits."""
        raise NotImplementedError

    def set_state(self, sim, x0: np.ndarray) -> None:
        """Place every simulation of a freshly reset `sim` at its initial state x0 (B, n)."""
        raise NotImplementedError

    def null_space_line(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """For planar systems: (point, unit direction) of the line in the plane of the first
        two state components on which IKC stalls with the rest at target; else None."""
        return None

    def measure(self, e: np.ndarray) -> np.ndarray:
        """Every measure of the error, (B, len(measures)), in the measures' units."""
        return np.stack([mm.of(e) for mm in self.measures], axis=-1)

    def state_label(self, i: int) -> str:
        """Component i's name for an axis of a figure, in file units."""
        return self.state_names[i] + (" [deg]" if self.angular[i] else "")

    def to_internal(self, values: np.ndarray) -> np.ndarray:
        """State values as written in grid files (angles in degrees) to radians."""
        out = np.array(values, dtype=float)
        out[..., np.asarray(self.angular)] = np.deg2rad(out[..., np.asarray(self.angular)])
        return out

    def to_display(self, x: np.ndarray) -> np.ndarray:
        """The inverse of `to_internal`."""
        out = np.array(x, dtype=float)
        out[..., np.asarray(self.angular)] = np.rad2deg(out[..., np.asarray(self.angular)])
        return out
