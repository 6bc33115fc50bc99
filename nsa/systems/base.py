"""The interface every benchmark system implements: a control-affine system in MuJoCo.

A system reads its control state out of a `mujoco.batch.Batch`, gives the Jacobian-like map
J(x) and the drift f(x) of `xdot = f(x) + J(x) u`, the error map `e = x_d (-) x`, and the
linear map from the controller's input u to the model's actuator controls. Everything is
batched: arrays carry a leading axis over the B simulations of the batch.

Physical constants (geometry, masses, limits) are read from the compiled model, never
repeated here: the MJCF is the one source of physical truth.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, NamedTuple

import numpy as np

from nsa.core import resources
from nsa.core.compiled import kernel
from nsa.core.errors import SpecError
from nsa.core.gl import import_mujoco
from nsa.core.linalg import wrap_angle
from nsa.systems.actuators import unlimited_free
from nsa.systems.prediction import StateKinematics

mujoco = import_mujoco()  # through the guard: a sweep must not need OpenGL

# A drift in the null space smaller than this (state units per second) is rounding: a
# current "along" the heading, at 180 deg, keeps 1e-16 of its speed across it.
NULL_DRIFT_RESOLUTION = 1e-9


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


class Observation(NamedTuple):
    """What a controller sees at one step, batched: x (B,n), J (B,n,m), f (B,n)."""

    x: np.ndarray
    J: np.ndarray
    f: np.ndarray


@kernel("void(f8[:], f8[:], b1[:], f8[:])", "(n),(n),(n)->(n)")
def difference(target, x, angular, e):
    """e = target (-) x (n,): the difference, the `angular` components wrapped to
    [-pi, pi)."""
    for i in range(len(x)):
        e[i] = target[i] - x[i]
        if angular[i]:
            e[i] = wrap_angle(e[i])


@kernel("void(f8[:], i8[:, :], f8[:], f8[:])", "(n),(M,k),(M)->(M)")
def norms(e, components, scale, out):
    """out[j] = scale[j] |e[components[j]]| (M,): the Euclidean norm of each measure's
    components (a row of indices, padded with -1), times its scale."""
    for j in range(components.shape[0]):
        total = 0.0
        for i in components[j]:
            if i >= 0:
                total += e[i] * e[i]
        out[j] = scale[j] * np.sqrt(total)


class Batch(mujoco.batch.Batch):
    """mujoco.batch.Batch, each of whose MjData fields is made once, at its first read, and
    then kept as an attribute: every field is a view of the Batch's own memory (its state
    rows, or an output buffer copied into after every call), which stays where it is, and
    mujoco.batch builds that view anew at each read, 7-14 us in a closed loop, where the
    systems read several fields a step. The batch every sweep steps."""

    def __getattr__(self, name: str) -> np.ndarray:
        value = super().__getattr__(name)  # only for MjData fields: others raise here
        self.__dict__[name] = value
        return value


class OneData:
    """One MjData seen as a batch of one: `OneData(d).qpos` is `d.qpos[None]`, a live view."""

    def __init__(self, data: mujoco.MjData):
        self._data = data

    def __getattr__(self, name: str) -> np.ndarray:
        # np.asarray: scalar fields (ncon, time) become (1,) arrays like a batch's
        return np.asarray(getattr(self._data, name))[None]


@dataclass(frozen=True)
class Drawing:
    """What the video and figure code draw of a system, declared in one place: the body
    whose path videos trail, the two state components of the figures' plane (in which the
    set where IKC stalls, `System.null_space_line`, lies), and the model camera videos
    look through (None: framed from above)."""

    trail_body: str
    plane: tuple[int, int] = (0, 1)
    camera: str | None = None


class System:
    """Base class of a control-affine system simulated by one MJCF model.

    Subclasses set the class attributes and implement `observe`, `actuator_controls` and
    `set_state`; the error map wraps the components marked `angular`. What generic code
    draws is the system's `drawing`, with the hooks `null_space_line`, `video_arrows` and
    `render_qpos`.
    """

    name: ClassVar[str]
    # Where the system's files are, found by its name: models/NAME.xml, benchmarks/NAME/
    # and results/NAME/ (its CI baselines). A system of another package sets its own.
    home: ClassVar[Path] = resources.home()
    state_names: ClassVar[tuple[str, ...]]
    angular: ClassVar[tuple[bool, ...]]  # wrapped in the error; degrees in grid files
    # Initial conditions beyond the control state that a grid may sweep and `set_state`
    # sets (a tail's configuration, an initial angular momentum); none by default.
    setup_names: ClassVar[tuple[str, ...]] = ()
    setup_angular: ClassVar[tuple[bool, ...]] = ()
    input_names: ClassVar[tuple[str, ...]]
    measures: ClassVar[tuple[Measure, ...]]
    drawing: ClassVar[Drawing]
    required: ClassVar[dict[str, tuple[str, ...]]] = {}  # bodies/joints/actuators it reads
    # Per-benchmark settings of the system (a benchmark's [parameters] table), by name with
    # their defaults; a system without any accepts none.
    parameters: ClassVar[dict[str, object]] = {}

    def __init__(
        self, model: mujoco.MjModel | str | Path | None = None, params: dict | None = None
    ):
        """The system on its own model, on a compiled `model`, or on the MJCF file at
        `model` (a user's variant of the robot, checked for what the system reads), with
        the benchmark's `params` (checked by `check_params`; defaults where left out)."""
        self.params = self.check_params(dict(params or {}))
        self.source: Path | None = None  # the MJCF file, where the model came from one
        if model is None or isinstance(model, (str, Path)):
            self.source = Path(model) if model is not None else self.model_path()
            model = self.load_model(self.source)
        self.model = model
        if self.model.nu == 0:
            raise SpecError(f"{self.name}: the model has no actuators")
        self.check_model(self.model)

    @classmethod
    def check_model(cls, model: mujoco.MjModel) -> None:
        """SpecError unless `model` has every named element the system reads."""
        kinds = {
            "body": model.nbody,
            "joint": model.njnt,
            "actuator": model.nu,
            "geom": model.ngeom,
            "site": model.nsite,
        }
        for kind, names in cls.required.items():
            have = {getattr(model, kind)(i).name for i in range(kinds[kind])}
            missing = [n for n in names if n not in have]
            if missing:
                raise SpecError(f"{cls.name}: the model lacks {kind} {', '.join(missing)}")

    @classmethod
    def check_params(cls, params: dict) -> dict:
        """The parameters with defaults filled in; SpecError names an unknown one. Systems
        with parameters extend it to check their values."""
        unknown = sorted(set(params) - set(cls.parameters))
        if unknown:
            known = ", ".join(cls.parameters) or "none"
            raise SpecError(
                f"{cls.name}: unknown parameters {', '.join(unknown)}; it takes: {known}"
            )
        return {**cls.parameters, **params}

    @classmethod
    def model_path(cls) -> Path:
        return cls.home / "models" / f"{cls.name}.xml"

    @classmethod
    def benchmark_dir(cls) -> Path:
        return cls.home / "benchmarks" / cls.name

    @classmethod
    def results_dir(cls) -> Path:
        """The committed reference runs, by benchmark, and their CI baselines (BENCHMARK/ci)."""
        return cls.home / "results" / cls.name

    @classmethod
    def load_model(cls, path: Path | None = None) -> mujoco.MjModel:
        """The compiled MJCF at `path` (default: the system's own); SpecError if it does
        not load."""
        path = cls.model_path() if path is None else Path(path)
        try:
            return mujoco.MjModel.from_xml_path(str(path))
        except ValueError as err:  # what MuJoCo raises for a missing or malformed file
            reason = " ".join(str(err).split())
            raise SpecError(f"{cls.name}: cannot load model {path}: {reason}") from None

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def initial_names(self) -> tuple[str, ...]:
        """What an initial condition gives: the control state, then the setup components."""
        return self.state_names + self.setup_names

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    def observe(self, sim) -> Observation:
        """The state, J and f of every simulation of `sim`.

        `sim` is a `mujoco.batch.Batch`, or `OneData(data)` for one MjData: both give MjData
        fields as (B, ...) arrays by attribute.
        """
        raise NotImplementedError

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """J(x) (B, n, m) for systems whose J depends on the control state alone; the
        kinematic twin (nsa.run.kinematic) needs it. Others read J from the simulation."""
        raise NotImplementedError(f"{self.name}: J depends on more than the state")

    @property
    def predicts(self) -> bool:
        """Whether the system declares the model a planning controller needs (`prediction`)."""
        return type(self).jacobian is not System.jacobian

    def prediction(self, sim, target, period: float, ends: float = np.inf) -> StateKinematics:
        """The model a planning controller (nsa.control.mpc) predicts the points of `sim`
        with, towards `target`, commanding every `period` seconds; made once per episode,
        which `ends` at that time (s on the simulations' clock; nsa.systems.prediction).
        By default the kinematics xdot = f + J(x) u with J from `jacobian` and f held at
        what the controller measures (nsa.systems.prediction). A system whose J depends
        on more than the control state gives its own."""
        if not self.predicts:
            raise SpecError(f"{self.name}: no kinematic model for planning controllers yet")
        return StateKinematics(self, sim, target, period, ends)

    def error(self, target: np.ndarray, x: np.ndarray) -> np.ndarray:
        """e = x_d (-) x: the difference, with angular components wrapped."""
        target, x = np.asarray(target, dtype=float), np.asarray(x, dtype=float)
        return difference.batch(target, x, np.asarray(self.angular, dtype=bool))

    observe_stage: ClassVar[int] = int(mujoco.mjtStage.mjSTAGE_NONE)
    """What `observe` needs computed at the state after each step: mjSTAGE_NONE for the
    state alone (qpos, qvel), mjSTAGE_POS for position-dependent fields (xpos, cinert, com)
    and so on. After a step MuJoCo's derived fields describe the state before it unless the
    stages are run again; the rollout steps with this stage, so that J never lags a step."""

    # The rates the system's inner loops measure in Python (a vehicle's DVL speeds and
    # gyro rate), in the order of the noise actuator_map takes, and which are turn rates
    # (their noise is given in deg/s). None by default: an actuator's own speed loop (a
    # servo's encoder) is inside MuJoCo's actuator.
    rate_names: ClassVar[tuple[str, ...]] = ()
    rate_angular: ClassVar[tuple[bool, ...]] = ()

    def actuator_map(self, sim, noise: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(G (B, nu, m), c (B, nu)) with actuator controls = G u + c, before limits, for
        every simulation of `sim`. A state-dependent inner loop (thrusters turning a speed
        command into force) makes G and c depend on the state, and reads its rates with
        `noise` (B, len(rate_names)) added, where the benchmark's sensing has some; by
        default G and c are the constant `input_map` and zero."""
        B = len(sim.qpos)
        G = np.broadcast_to(self.input_map, (B, *self.input_map.shape))
        return G, np.zeros((B, self.model.nu))

    @property
    def input_map(self) -> np.ndarray:
        """The constant (nu, m) map from u to actuator controls, for systems that have one."""
        raise NotImplementedError(f"{self.name}: no constant input map; see actuator_map")

    def actuator_controls(self, u: np.ndarray, sim) -> np.ndarray:
        """Actuator controls (B, nu) that realise the input u (B, m), before limits."""
        G, c = self.actuator_map(sim)
        return np.einsum("bij,bj->bi", G, u) + c

    def varies_with_state(self, method: str) -> bool:
        """Whether the map `method` ("actuator_map", "control_range" or "range_barrier")
        can change as the state moves: where the system overrides it. The base class's
        read the model and the Batch's per-simulation fields alone, so the rollout reads
        those once per episode instead of once per command."""
        return getattr(type(self), method) is not getattr(System, method)

    def control_range(self, sim) -> np.ndarray:
        """The admissible actuator controls (B, nu, 2) of every simulation of `sim` now,
        +-inf where unlimited. By default the model's ctrlrange; a system whose actuators
        must slow down near a joint's stop (so that its range is kept by the commands, not
        by the stop) narrows it with the state. The rollout limits every command into it.
        A Batch whose ctrlrange is swept per simulation (Batch.expand) gives its own."""
        m = self.model
        expanded = getattr(sim, "expanded", None)  # None for one MjData
        per_sim = None if expanded is None else expanded("actuator_ctrlrange")
        ranges = unlimited_free(
            m.actuator_ctrllimited, m.actuator_ctrlrange if per_sim is None else per_sim
        )
        return np.broadcast_to(ranges, (len(sim.qpos), m.nu, 2))

    def range_barrier(self, sim) -> np.ndarray | None:
        """The gradient (B, m), in the inputs u, of a barrier W on the ranges of the joints
        the inputs move, for every simulation of `sim` (nsa.systems.stops: zero in the
        middle of each range, growing without bound at its stops). Controllers may keep W
        down with their commands (InputLimits.range_gradient). None (the default): the
        inputs move no joint whose range the commands must keep."""
        return None

    def scored(self, sim) -> np.ndarray | None:
        """(B,) bool: where a run ends now and is judged at this state (a landing jump is
        scored at touchdown). The rollout stops stepping such a simulation, which is no
        failure, and its final error and convergence are those of this moment. None (the
        default): runs end at the horizon only."""
        return None

    def time_to_score(self, sim) -> np.ndarray | None:
        """(B,) s: how long until each run is predicted to be scored (`scored`), for a
        planner to weigh the error then (a jump's touchdown, from its ballistic flight).
        None (the default): runs end at the horizon, or the system cannot tell."""
        return None

    def scored_failure(self, sim) -> np.ndarray | None:
        """(B,) str: at a scored state (`scored`), why it fails the task whatever its error
        ("" where it does not): a jump that lands on its tail. None (the default): only the
        error decides."""
        return None

    def landing_clearance(self, sim) -> np.ndarray | None:
        """(B,) m: how far above the floor the parts that must not touch down are (a tail),
        the margin `scored_failure` judges; planners keep it positive at touchdown. None
        (the default): nothing of the kind."""
        return None

    def at_stop(self, sim) -> np.ndarray | None:
        """(B,) bool: where a joint whose range the commands must keep sits at its stop
        now, for the per-point fraction of steps at a stop; None (the default): the system
        has no such joints."""
        return None

    def before_step(self, sim) -> None:
        """Called by the rollout before every physics step, after the controls are written:
        for what changes the model or the medium with the state (a current that varies in
        space, an observer's update). By default nothing."""

    def render_qpos(self, sim) -> np.ndarray:
        """qpos (B, nq) that places every simulation of `sim` on the model's own fields,
        as a video renders it (one MjData of the unexpanded model). By default sim.qpos; a
        system whose Batch expands the kinematic fields (turned joint axes) re-expresses it."""
        return np.array(sim.qpos)

    def video_arrows(self, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        """Arrows (A, 2, 3), tail and head in world coordinates, that a video of the run
        from x0 (n or n + setup,), internal units, draws over the region lo..hi (3,) it
        frames: e.g. the velocity of a medium on a grid. None (the default): no arrows."""
        return None

    def drift_at_target(self, x0: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        """The drift f (B, n) at the target for each initial condition x0 (B, n or n +
        setup): what a controller holding the target must cancel. None (the default): a
        system without a drift that persists at the target."""
        return None

    def null_drift(self, x0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """|(I - J J+) f| (B,) at the target: the part of the drift there that lies in
        the null space of J+, which no input cancels (the seed: a bounded neighbourhood,
        not convergence; e.g. a current across the target heading). Zero without drift."""
        f = self.drift_at_target(np.atleast_2d(x0), target)
        if f is None:
            return np.zeros(len(np.atleast_2d(x0)))
        J = self.jacobian(np.broadcast_to(target, f.shape))
        in_range = np.einsum("bij,bj->bi", J, np.einsum("bij,bj->bi", np.linalg.pinv(J), f))
        return np.linalg.norm(f - in_range, axis=-1)

    def unreachable(self, x0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Per initial condition x0 (B, n or n + setup), why the target cannot be held at
        all, or "" where it can: such a point is reported with its reason, not counted as
        converged or as a controller's failure. By default, where the drift at the target
        has a part in the null space of J+ (null_drift, beyond rounding): no input
        cancels it; a system adds its own reasons (a current stronger than the thrust)."""
        across = self.null_drift(x0, target) > NULL_DRIFT_RESOLUTION
        return np.where(across, "drift in the null space at the target", "").astype(object)

    def set_state(self, sim, x0: np.ndarray) -> None:
        """Place every simulation of a freshly reset `sim` at its initial condition x0:
        (B, n), or (B, n + len(setup_names)) with the setup components after the state.

        State a system keeps per batch (views of the Batch, an online estimate) is assigned
        to attributes here, never written into arrays made in __init__: the rollout runs
        side-by-side lanes on shallow copies of one system."""
        raise NotImplementedError

    def null_space_line(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(point, unit direction), in the `plane` components and file units, of the line on
        which IKC stalls with the rest of the state at target; None if the system has no
        such line to draw."""
        return None

    def check_state(self, x: np.ndarray, what: str) -> None:
        """SpecError unless every state or initial condition x (B, n or n + setup), internal
        units, can be set; systems with bounded components (joint ranges) extend it."""
        if not np.isfinite(x).all():
            raise SpecError(f"{self.name}: every {what} must be finite")

    def measure(self, e: np.ndarray) -> np.ndarray:
        """Every measure of the error, (B, len(measures)), in the measures' units."""
        return norms.batch(np.asarray(e, dtype=float), *self.measure_table())

    @classmethod
    @functools.cache
    def measure_table(cls) -> tuple[np.ndarray, np.ndarray]:
        """The measures as `norms` takes them: each one's components (a row, padded with
        -1) and its scale."""
        widest = max(len(m.components) for m in cls.measures)
        components = np.array(
            [m.components + (-1,) * (widest - len(m.components)) for m in cls.measures]
        )
        return components, np.array([m.scale for m in cls.measures], dtype=float)

    def state_label(self, i: int) -> str:
        """Component i's name for an axis of a figure, in file units."""
        angular = self._angular(len(self.initial_names))[i]
        return self.initial_names[i] + (" [deg]" if angular else "")

    def _angular(self, size: int) -> np.ndarray:
        """Which of the first `size` components of an initial condition are angles."""
        flags = np.array(self.angular + self.setup_angular, dtype=bool)
        if size not in (self.n, len(flags)):
            raise ValueError(
                f"{self.name}: {size} values; a state has {self.n}, an initial "
                f"condition {len(flags)}"
            )
        return flags[:size]

    def to_internal(self, values: np.ndarray) -> np.ndarray:
        """States or initial conditions as written in files (angles in degrees) to radians."""
        out = np.array(values, dtype=float)
        angular = self._angular(out.shape[-1])
        out[..., angular] = np.deg2rad(out[..., angular])
        return out

    def to_display(self, x: np.ndarray) -> np.ndarray:
        """The inverse of `to_internal`."""
        out = np.array(x, dtype=float)
        angular = self._angular(out.shape[-1])
        out[..., angular] = np.rad2deg(out[..., angular])
        return out
