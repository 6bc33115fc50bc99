"""Model parameters swept per simulation: a benchmark's `[model.NAME]` tables.

    [model.wheel_speed]                       # NAME: a grid axis; results group by it
    field = "actuator_ctrlrange"              # an MjModel array field, or "opt.NAME"
    elements = ["left_wheel", "right_wheel"]  # the field's elements by name; default: all
    column = 1                                # one column of each row; default: all
    scale = { min = 0.25, max = 1.0, num = 4 }  # multiplies the model's values, or
    # value = 3.0                             # sets them (compiled units: SI, radians)

The values are grid components like the initial state's, so every initial state runs under
every value. They are written into each simulation of the Batch with `Batch.expand` (one
compiled model for the whole sweep, not one per value), before the reset, and followed by
`Batch.set_const` where MuJoCo derives constants from the field (a body's mass -> subtree
masses, inertia-derived weights). A system reads its constants from the nominal model when
it is built, so a field the system also reads itself (a wheel radius) is swept as a plant
the controller does not know: a robustness sweep, not a redesign.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.core.errors import SpecError, check_keys
from nsa.core.gl import import_mujoco

mujoco = import_mujoco()

MODES = ("scale", "value")
# Fields whose dependants only the compiler computes (no set_const covers them), or that the
# runner itself reads from the model: a per-simulation value would leave them inconsistent.
REFUSED = {
    "opt.timestep": "the rollout times its steps and records by the model's timestep",
    "geom_size": "the compiler derives geom_rbound and geom_aabb from it",
    "geom_rbound": "the compiler derives it from geom_size",
    "geom_aabb": "the compiler derives it from geom_size",
}
# MjModel field prefix -> the kind of element its rows are, to name them.
KINDS = {
    "body": mujoco.mjtObj.mjOBJ_BODY,
    "jnt": mujoco.mjtObj.mjOBJ_JOINT,
    "geom": mujoco.mjtObj.mjOBJ_GEOM,
    "site": mujoco.mjtObj.mjOBJ_SITE,
    "cam": mujoco.mjtObj.mjOBJ_CAMERA,
    "light": mujoco.mjtObj.mjOBJ_LIGHT,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "tendon": mujoco.mjtObj.mjOBJ_TENDON,
    "sensor": mujoco.mjtObj.mjOBJ_SENSOR,
    "eq": mujoco.mjtObj.mjOBJ_EQUALITY,
    "pair": mujoco.mjtObj.mjOBJ_PAIR,
}


@dataclass(frozen=True)
class ModelParam:
    """Where one swept parameter goes in the model, and how (`mode`: scale or value)."""

    field: str
    mode: str
    elements: tuple[str, ...] | None = None
    column: int | None = None

    @classmethod
    def from_table(cls, name: str, table: dict, source: str) -> tuple[ModelParam, object]:
        """The parameter and its raw values (a number or {min, max, num}) from a TOML
        table; or, from a summary's benchmark entry, the parameter with values None."""
        if not isinstance(table, dict):
            raise SpecError(f"{source}: [model.{name}] must be a table")
        check_keys(
            table, ("field", "elements", "column", "mode", *MODES), f"{source}: model.{name}"
        )
        given = [m for m in MODES if m in table]
        mode = table.get("mode")
        if mode is None and len(given) != 1:
            raise SpecError(f"{source}: model.{name} needs exactly one of scale or value")
        mode = mode or given[0]
        if mode not in MODES:
            raise SpecError(f"{source}: model.{name}: mode must be scale or value, got {mode!r}")
        field = table.get("field")
        if not isinstance(field, str):
            raise SpecError(f"{source}: model.{name} needs a field name (a string)")
        elements = table.get("elements")
        if elements is not None:
            if not isinstance(elements, list) or not all(isinstance(e, str) for e in elements):
                raise SpecError(f"{source}: model.{name}: elements must be a list of names")
            elements = tuple(elements)
        column = table.get("column")
        if column is not None and (not isinstance(column, int) or isinstance(column, bool)):
            raise SpecError(f"{source}: model.{name}: column must be a whole number")
        return cls(field, mode, elements, column), table.get(mode) if given else None

    def to_json(self) -> dict:
        return {
            "field": self.field,
            "mode": self.mode,
            "elements": None if self.elements is None else list(self.elements),
            "column": self.column,
        }

    def index(self, model: mujoco.MjModel, name: str) -> tuple:
        """The index into the field's per-simulation value (no batch axis); SpecError for
        a field, element or column the model does not have or that cannot be swept."""
        if self.field in REFUSED:
            raise SpecError(f"model.{name}: {self.field} cannot be swept: {REFUSED[self.field]}")
        nominal = nominal_value(model, self.field, name)
        if nominal.dtype.kind != "f":
            raise SpecError(f"model.{name}: {self.field} is not a real-valued field")
        if nominal.ndim == 0:  # a scalar option (opt.density): one value, nothing to pick
            if self.elements is not None or self.column is not None:
                raise SpecError(f"model.{name}: {self.field} is one number: no elements, columns")
            return ()
        rows = slice(None)
        if self.elements is not None:
            kind = KINDS.get(self.field.split("_")[0])
            if kind is None or self.field.startswith("opt."):
                raise SpecError(f"model.{name}: {self.field} has no named elements")
            ids = [mujoco.mj_name2id(model, kind, e) for e in self.elements]
            missing = [e for e, i in zip(self.elements, ids) if i < 0]
            if missing or not ids:
                raise SpecError(
                    f"model.{name}: the model has no {kind.name.removeprefix('mjOBJ_').lower()}"
                    f" {', '.join(missing) or '(none named)'}"
                )
            rows = np.array(ids)
        if self.column is None:
            return (rows,)
        if nominal.ndim < 2 or not 0 <= self.column < nominal.shape[-1]:
            width = nominal.shape[-1] if nominal.ndim >= 2 else 1
            raise SpecError(
                f"model.{name}: {self.field} has {width} columns; column {self.column} is not one"
            )
        return (rows, self.column)


def nominal_value(model: mujoco.MjModel, field: str, name: str) -> np.ndarray:
    """A copy of the model's value of `field` ("opt.NAME" for an option)."""
    obj = model
    parts = field.split(".")
    if not (len(parts) == 1 or (len(parts) == 2 and parts[0] == "opt")):
        raise SpecError(f"model.{name}: {field!r} is not an MjModel field or opt.NAME")
    for part in parts:
        obj = getattr(obj, part, None)
        if obj is None or part.startswith("_"):
            raise SpecError(f"model.{name}: MjModel has no field {field!r}")
    if not isinstance(obj, np.ndarray):
        obj = np.asarray(obj)
    return np.array(obj)


def check_values(name: str, param: ModelParam, values: np.ndarray) -> None:
    if not np.isfinite(values).all():
        raise SpecError(f"model.{name}: values must be finite")
    if param.mode == "scale" and (values <= 0).any():
        raise SpecError(f"model.{name}: a scale must be positive, got {values.min():g}")


class ModelValues:
    """The swept parameters' values (B, P) of a block of simulations, and where each goes:
    `apply` writes them into a Batch, `take` follows a lane's simulations."""

    def __init__(self, model: mujoco.MjModel, params: dict[str, ModelParam], values):
        self.params = params
        self.values = np.asarray(values, dtype=float).reshape(-1, len(params))
        self._index = {n: p.index(model, n) for n, p in params.items()}
        self._nominal = {n: nominal_value(model, p.field, n) for n, p in params.items()}
        self._set_const = any(
            p.field in mujoco.MjModel._setconst_inputs or p.field.startswith("opt.")
            for p in params.values()
        )

    def take(self, part: np.ndarray) -> ModelValues:
        out = object.__new__(ModelValues)
        out.__dict__.update(self.__dict__, values=self.values[part])
        return out

    def per_simulation(self, name: str, value: np.ndarray, nominal: np.ndarray) -> np.ndarray:
        """What simulation i's entries of the field become, (B, *entries)."""
        base = nominal[self._index[name]]
        v = value.reshape(-1, *([1] * base.ndim))
        if self.params[name].mode == "scale":
            return base * v
        return np.broadcast_to(v, (len(v), *base.shape))

    def apply(self, batch) -> None:
        """Write every simulation's values into `batch` (call before its reset)."""
        for j, (name, param) in enumerate(self.params.items()):
            field = batch.expand(param.field)
            new = self.per_simulation(name, self.values[:, j], self._nominal[name])
            field[(slice(None), *self._index[name])] = new
        if self._set_const:
            batch.set_const()

    def apply_to_model(self, model: mujoco.MjModel, i: int) -> None:
        """Simulation i's values written into one MjModel (a copy of the nominal one)."""
        for j, (name, param) in enumerate(self.params.items()):
            parts = param.field.split(".")
            obj = model.opt if parts[0] == "opt" else model
            new = self.per_simulation(name, self.values[i : i + 1, j], self._nominal[name])[0]
            if self._nominal[name].ndim == 0:
                setattr(obj, parts[-1], float(new))
            else:
                getattr(obj, parts[-1])[self._index[name]] = new
        if self._set_const:
            mujoco.mj_setConst(model, mujoco.MjData(model))
