"""Benchmark definitions: `benchmarks/SYSTEM/NAME.toml` read, listed, overridden and checked.

A file names the benchmark (`name`, `description`, `tags`, the reduced `ci_size` of its CI
regression), the target, the grid of initial states, the horizon, the tolerances of the
error measures, the sensing, changed actuator limits (`[limits]`) and joint ranges
(`[joint_ranges]`), and labelled controller settings: `[controllers.LABEL]` with a
`type` (default: the label itself), its gains and how the runner limits its commands, so
that two settings of one controller can run side by side (nsa.benchmark.controllers);
`[parameters]` holds the system's own settings (System.parameters).

Sweeps beyond the initial states: `[model.NAME]` tables sweep MjModel fields per simulation
(nsa.benchmark.model_params: `field`, `elements`, `column`, and `scale` or `value`, a number or
{min, max, num}); they are grid axes after the state's, so every initial state runs under
every value. A controller gain given as {min, max, num} expands into labelled settings,
one per value (nsa.benchmark.controllers).
Values are in the file units (angles in degrees); the system converts them. A system has
one benchmark tagged `default`.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from nsa.benchmark.controllers import ControllerEntry, parse_controllers
from nsa.benchmark.grid import Axis, Grid, component
from nsa.benchmark.model_params import ModelParam, ModelValues, check_values
from nsa.benchmark.sensing import Sensing
from nsa.control import BaseController
from nsa.core.errors import BenchmarkError, ControllerError, GridError, SpecError, check_keys
from nsa.core.gl import import_mujoco
from nsa.systems import System

mujoco = import_mujoco()  # through the guard: a sweep must not need OpenGL

DEFAULT_TAG = "default"
# The keys and tables a benchmark file may have (module docstring).
FILE_KEYS = (
    "system",
    "name",
    "description",
    "tags",
    "ci_size",
    "horizon",
    "target",
    "initial",
    "samples",
    "seed",
    "tolerance",
    "sensing",
    "limits",
    "joint_ranges",
    "parameters",
    "model",
    "ceiling",
    "controllers",
)


@dataclass(frozen=True)
class Benchmark:
    system: str
    horizon: float
    target: dict[str, float]
    grid: Grid
    tolerance: dict[str, float]
    controllers: dict[str, ControllerEntry] = field(default_factory=dict)  # by label
    sensing: Sensing = Sensing()
    name: str = "default"
    description: str = ""
    tags: tuple[str, ...] = ()
    ci_size: int | None = None  # points per swept axis of the CI regression; None: none
    # Actuator control ranges changed from the model's: {actuator: [lo, hi]}, or
    # {"scale": s} to scale every range (e.g. half the wheel-speed limit).
    limits: dict = field(default_factory=dict)
    # Joint ranges changed from the model's, {joint: [lo, hi]} in file units (deg for a
    # hinge, m for a slide): a diagnostic variant of the robot (a tail without its stops).
    joint_ranges: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)  # the system's [parameters] table
    model: dict[str, ModelParam] = field(default_factory=dict)  # swept model fields by name
    ceiling: str | None = None  # the reachability ceiling's file, beside the benchmark file

    def make_system(self, cls: type[System], model=None) -> System:
        """The system on its model (or `model`: a compiled model, or an MJCF file), with
        this benchmark's joint ranges and actuator limits applied. The joint ranges are set
        before the system is built, for it reads its joints' ranges then (the stop rule)."""
        if self.joint_ranges:
            source = Path(model) if isinstance(model, (str, Path)) else None
            if model is None:
                source = cls.model_path()
            compiled = copy.deepcopy(model) if source is None else cls.load_model(source)
            _set_joint_ranges(compiled, self.joint_ranges)
            system = cls(compiled, self.parameters)
            system.source = source  # the file it came from, for the provenance
        else:
            system = cls(model, self.parameters)
        m = system.model
        names = [m.actuator(i).name for i in range(m.nu)]
        for name, value in self.limits.items():
            if name == "scale":
                if not (isinstance(value, (int, float)) and 0 < value < math.inf):
                    raise SpecError(f"limits: scale must be a positive number, got {value!r}")
                m.actuator_ctrlrange[:] *= value
                continue
            if name not in names:
                raise SpecError(f"limits: no actuator {name!r}; the model has {', '.join(names)}")
            m.actuator_ctrlrange[names.index(name)] = _range("limits", name, value)
            m.actuator_ctrllimited[names.index(name)] = 1
        return system

    def check(self, system: System) -> None:
        """Raise a SpecError unless every part fits `system`: all before anything runs."""
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise SpecError(f"horizon must be positive and finite, got {self.horizon}")
        system.check_params(self.parameters)
        clash = sorted(set(self.model) & set(system.initial_names))
        if clash:
            raise SpecError(f"model parameters {', '.join(clash)} clash with state components")
        self.grid.validate(self.grid_names(system))
        values = self.model_values(system)
        if values is not None:
            for j, (name, param) in enumerate(self.model.items()):
                check_values(name, param, values.values[:, j])
        check_keys(self.target, system.state_names, "target")
        _check_given(self.target, system.state_names, "target")
        if not all(math.isfinite(v) for v in self.target.values()):
            raise SpecError(f"target must be finite, got {self.target}")
        names = [m.name for m in system.measures]
        check_keys(self.tolerance, names, "tolerance")
        _check_given(self.tolerance, names, "tolerance")
        for name, tol in self.tolerance.items():
            if not (math.isfinite(tol) and tol > 0):
                raise SpecError(f"tolerance {name} must be positive and finite, got {tol}")
        if self.ci_size is not None and self.ci_size < 1:
            raise SpecError(f"ci_size must be at least 1, got {self.ci_size}")
        self.sensing.validate(system.state_names, system.dt, system.rate_names)
        system.check_state(self.target_state(system)[None], "target")
        system.check_state(self.initial_states(system), "initial state")
        for label, controller in self.build_controllers().items():
            try:
                controller.check_dimensions(system.n, len(system.input_names))
            except ValueError as err:
                raise ControllerError(f"controller {label}: {err}") from None
            if controller.predicts and not system.predicts:
                raise ControllerError(
                    f"controller {label}: {controller.name} plans on the system's kinematic "
                    f"model, which {system.name} does not declare yet (System.prediction)"
                )

    def target_state(self, system: System) -> np.ndarray:
        return system.to_internal([self.target[s] for s in system.state_names])

    def grid_names(self, system: System) -> tuple[str, ...]:
        """The grid's components in lattice order: the state's, then the model's."""
        return system.initial_names + tuple(self.model)

    def initial_states(self, system: System) -> np.ndarray:
        """Initial conditions (B, n + setup), internal units."""
        points = self.grid.points(self.grid_names(system))
        return system.to_internal(points[:, : len(system.initial_names)])

    def model_values(self, system: System) -> ModelValues | None:
        """The swept model parameters of every grid point, or None without any."""
        if not self.model:
            return None
        points = self.grid.points(self.grid_names(system))
        return ModelValues(system.model, self.model, points[:, len(system.initial_names) :])

    def tolerances(self, system: System) -> np.ndarray:
        return np.array([self.tolerance[m.name] for m in system.measures])

    def build_controllers(self) -> dict[str, BaseController]:
        """The labelled controllers; ControllerError names a bad type or gain. A type is a
        registered name or a plug-in's import path, `package.module:Class`."""
        if not self.controllers:
            raise ControllerError("the benchmark has no controllers")
        return {label: entry.build(label) for label, entry in self.controllers.items()}

    def limiting(self, label: str) -> str:
        """How the runner limits controller `label`'s commands: "scale" (default), "clip"."""
        return self.controllers[label].limiting_mode

    def to_json(self) -> dict:
        return {
            "system": self.system,
            "name": self.name,
            "description": self.description,
            "tags": list(self.tags),
            "ci_size": self.ci_size,
            "horizon": self.horizon,
            "target": self.target,
            "grid": self.grid.to_json(),
            "tolerance": self.tolerance,
            "controllers": {k: v.to_json() for k, v in self.controllers.items()},
            "sensing": self.sensing.to_json(),
            "limits": self.limits,
            **({} if not self.joint_ranges else {"joint_ranges": self.joint_ranges}),
            "parameters": self.parameters,
            "model": {k: v.to_json() for k, v in self.model.items()},
            **({} if self.ceiling is None else {"ceiling": self.ceiling}),
        }

    def with_overrides(
        self,
        *,
        controllers: list[str] | None = None,
        size: int | None = None,
        axes: dict[str, Axis] | None = None,
        samples: int | None = None,
        seed: int | None = None,
        horizon: float | None = None,
        tolerance: dict[str, float] | None = None,
        sensing: Sensing | None = None,
        extra_controllers: dict[str, ControllerEntry] | None = None,
    ) -> Benchmark:
        comps = dict(self.grid.components)
        if size is not None:
            if size < 1:
                raise GridError(f"--size must be at least 1, got {size}")
            comps = {
                k: replace(v, num=size) if isinstance(v, Axis) else v for k, v in comps.items()
            }
        for name, axis in (axes or {}).items():
            if name not in comps:
                raise GridError(f"unknown grid axis {name!r}; axes: {', '.join(comps)}")
            comps[name] = axis
        grid = Grid(
            comps,
            samples if samples is not None else self.grid.samples,
            seed if seed is not None else self.grid.seed,
        )
        chosen = self.controllers
        if controllers is not None:
            unknown = [c for c in controllers if c not in self.controllers]
            if unknown:
                raise ControllerError(
                    f"unknown controllers {', '.join(unknown)}; "
                    f"this benchmark has {', '.join(self.controllers)}"
                )
            chosen = {c: self.controllers[c] for c in controllers}
        for label, entry in (extra_controllers or {}).items():  # e.g. a plug-in's
            if label in chosen:
                raise ControllerError(
                    f"controller label {label!r} is taken; the benchmark has {', '.join(chosen)}"
                )
            chosen = {**chosen, label: entry}
        tol = dict(self.tolerance)
        for name, value in (tolerance or {}).items():
            if name not in tol:
                raise SpecError(f"unknown tolerance {name!r}; measures: {', '.join(tol)}")
            tol[name] = value
        return replace(
            self,
            grid=grid,
            controllers=chosen,
            tolerance=tol,
            horizon=self.horizon if horizon is None else horizon,
            sensing=self.sensing if sensing is None else sensing,
        )


def _range(where: str, name: str, value) -> tuple[float, float]:
    """[lo, hi] as numbers with lo < hi; SpecError naming `where` and `name` if not."""
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise SpecError(f"{where}: {name} must be [lo, hi], got {value!r}") from None
    if not lo < hi:  # also false for NaN
        raise SpecError(f"{where}: {name} needs lo < hi, got [{lo}, {hi}]")
    return lo, hi


def _set_joint_ranges(m, ranges: dict) -> None:
    """Set the named hinges' and slides' ranges of the compiled model `m` (file units)."""
    names = [m.joint(i).name for i in range(m.njnt)]
    units = {int(mujoco.mjtJoint.mjJNT_HINGE): math.pi / 180, int(mujoco.mjtJoint.mjJNT_SLIDE): 1.0}
    for name, value in ranges.items():
        if name not in names:
            raise SpecError(f"joint_ranges: no joint {name!r}; the model has {', '.join(names)}")
        j = names.index(name)
        if int(m.jnt_type[j]) not in units:
            raise SpecError(f"joint_ranges: {name} is neither a hinge nor a slide")
        m.jnt_range[j] = np.multiply(_range("joint_ranges", name, value), units[int(m.jnt_type[j])])
        m.jnt_limited[j] = 1


def _check_given(given: dict, names, where: str) -> None:
    missing = [n for n in names if n not in given]
    if missing:
        raise SpecError(
            f"{where} must give every one of {', '.join(names)}; missing {', '.join(missing)}"
        )


def _model(data: dict, source: str) -> tuple[dict[str, ModelParam], dict]:
    """The [model.NAME] tables: the parameters, and their values as grid components."""
    table = data.get("model", {})
    if not isinstance(table, dict):
        raise SpecError(f"{source}: [model] must hold [model.NAME] tables")
    params, comps = {}, {}
    for name, entry in table.items():
        params[name], raw = ModelParam.from_table(name, entry, source)
        if raw is not None:  # raw: read as the grid's other components are
            comps[name] = raw
    return params, comps


def _whole(value, what: str, source: str) -> int | None:
    if value is not None and (not isinstance(value, int) or isinstance(value, bool)):
        raise SpecError(f"{source}: {what} must be a whole number, got {value!r}")
    return value


def _sensing(table: dict, source: str) -> Sensing:
    """The `[sensing]` table: control_period, delay (s), noise = {component = std}, seed."""
    check_keys(table, ("control_period", "delay", "noise", "seed"), f"{source}: [sensing]")
    period = table.get("control_period")
    return Sensing(
        control_period=None if period is None else float(period),
        delay=float(table.get("delay", 0.0)),
        noise={k: float(v) for k, v in dict(table.get("noise", {})).items()},
        seed=_whole(table.get("seed", 0), "sensing seed", source),
    )


def load_benchmark(path: Path) -> Benchmark:
    """Read a benchmark TOML file; SpecError says what is wrong with it."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as err:
        raise SpecError(f"cannot read benchmark file {path}: {err.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    check_keys(data, FILE_KEYS, str(path))
    return benchmark_from_dict(data, str(path))


def benchmark_from_dict(data: dict, source: str) -> Benchmark:
    """A Benchmark from the TOML layout (`[initial]`, top-level `samples` and `seed`), or
    from the `benchmark` entry of a summary.json (`grid`: components, samples, seed)."""
    try:
        grid = data.get("grid", {})
        model, model_comps = _model(data, source)
        # a summary's grid holds the model's components already; a file's [initial] does not
        initial = grid.get("components", {**data.get("initial", {}), **model_comps})
        samples = _whole(grid.get("samples", data.get("samples")), "samples", source)
        seed = _whole(grid.get("seed", data.get("seed", 0)), "seed", source)
        tags = data.get("tags", [])
        if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
            raise SpecError(f"{source}: tags must be a list of strings, got {tags!r}")
        return Benchmark(
            system=str(data["system"]),
            name=str(data.get("name", Path(source).stem)),
            description=str(data.get("description", "")),
            tags=tuple(tags),
            ci_size=_whole(data.get("ci_size"), "ci_size", source),
            horizon=float(data["horizon"]),
            target={k: float(v) for k, v in data["target"].items()},
            grid=Grid({k: component(k, v) for k, v in initial.items()}, samples, seed),
            tolerance={k: float(v) for k, v in data["tolerance"].items()},
            controllers=parse_controllers(data["controllers"], source),
            sensing=_sensing(data.get("sensing", {}), source),
            limits=dict(data.get("limits", {})),
            joint_ranges=dict(data.get("joint_ranges", {})),
            parameters=dict(data.get("parameters", {})),
            model=model,
            ceiling=None if data.get("ceiling") is None else str(data["ceiling"]),
        )
    except KeyError as err:
        raise SpecError(f"{source}: missing {err.args[0]!r}") from None
    except BenchmarkError:
        raise
    except (TypeError, ValueError, AttributeError) as err:
        raise SpecError(f"{source}: {err}") from None


def benchmark_files(system: type[System] | System) -> dict[str, Path]:
    """The system's benchmark files by name, from its benchmark folder."""
    folder = system.benchmark_dir()
    return {p.stem: p for p in sorted(folder.glob("*.toml"))} if folder.is_dir() else {}


def benchmark_path(system: type[System] | System, name: str | None = None) -> Path:
    """The file of benchmark `name` of `system`, or of its default one; a `name` that ends
    in .toml is a benchmark file of one's own, wherever it is."""
    if name is not None and name.endswith(".toml"):
        return Path(name)
    files = benchmark_files(system)
    if name is None:
        defaults = [p for p in files.values() if DEFAULT_TAG in load_benchmark(p).tags]
        if len(defaults) != 1:
            raise SpecError(
                f"{system.name}: {len(defaults)} benchmarks are tagged "
                f"{DEFAULT_TAG!r} in {system.benchmark_dir()}; need one"
            )
        return defaults[0]
    if name not in files:
        raise SpecError(
            f"{system.name} has no benchmark {name!r}; it has: {', '.join(files) or 'none'}"
        )
    return files[name]


def default_benchmark(system: type[System] | System) -> Benchmark:
    return load_benchmark(benchmark_path(system))
