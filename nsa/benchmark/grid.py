"""Initial-state grids: per state component either a fixed value or a swept axis.

Values are in the units of the benchmark files (angles in degrees); `Grid.states` turns
them into the system's internal units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nsa.core.errors import GridError, check_keys


@dataclass(frozen=True)
class Axis:
    min: float
    max: float
    num: int

    def __post_init__(self):
        if not (np.isfinite(self.min) and np.isfinite(self.max)):
            raise GridError(f"axis bounds must be finite, got {self.min}..{self.max}")
        if self.max < self.min:
            raise GridError(f"axis max {self.max} is below min {self.min}")
        if self.num < 1:
            raise GridError(f"an axis needs at least one point, got num={self.num}")

    def values(self) -> np.ndarray:
        return np.linspace(self.min, self.max, self.num)

    @classmethod
    def parse(cls, text: str) -> Axis:
        """An axis written MIN:MAX:NUM, as on the command line."""
        parts = text.split(":")
        try:
            if len(parts) != 3:
                raise ValueError
            lo, hi, num = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise GridError(f"an axis is MIN:MAX:NUM with numbers, got {text!r}") from None
        return cls(lo, hi, num)


@dataclass(frozen=True)
class Grid:
    """Initial states: `components` maps every state name to a float or an Axis."""

    components: dict[str, float | Axis]
    samples: int | None = None  # None: the lattice; else this many uniform random draws
    seed: int = 0

    def validate(self, state_names: tuple[str, ...]) -> None:
        check_keys(self.components, state_names, "grid [initial]", GridError)
        missing = [s for s in state_names if s not in self.components]
        if missing:
            raise GridError(
                f"grid [initial] must give every one of {', '.join(state_names)}; "
                f"missing {', '.join(missing)}"
            )
        for name, value in self.components.items():
            if not isinstance(value, Axis) and not np.isfinite(value):
                raise GridError(f"grid value of {name} must be finite, got {value}")
        if self.samples is not None and self.samples < 1:
            raise GridError(f"samples must be at least 1, got {self.samples}")
        if self.seed < 0:
            raise GridError(f"seed must be non-negative, got {self.seed}")

    def size(self, state_names: tuple[str, ...]) -> int:
        """How many initial states `points` gives, without making them."""
        if self.samples is not None:
            return self.samples
        return math.prod(
            v.num for s, v in self.components.items() if s in state_names and isinstance(v, Axis)
        )

    def points(self, state_names: tuple[str, ...]) -> np.ndarray:
        """The initial states (B, n) in file units, lattice order: last swept axis fastest."""
        self.validate(state_names)
        if self.samples is not None:
            rng = np.random.default_rng(self.seed)
            cols = []
            for s in state_names:
                v = self.components[s]
                cols.append(
                    rng.uniform(v.min, v.max, self.samples)
                    if isinstance(v, Axis)
                    else np.full(self.samples, float(v))
                )
            return np.stack(cols, axis=1)
        axes = [
            self.components[s].values()
            if isinstance(self.components[s], Axis)
            else np.array([float(self.components[s])])
            for s in state_names
        ]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def to_json(self) -> dict:
        comps = {
            k: ({"min": v.min, "max": v.max, "num": v.num} if isinstance(v, Axis) else v)
            for k, v in self.components.items()
        }
        return {"components": comps, "samples": self.samples, "seed": self.seed}


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def component(name: str, value) -> float | Axis:
    """A grid component as a file gives it: a number, or an axis {min, max, num} with a
    whole num; GridError, naming it, says what is wrong."""
    if isinstance(value, dict):
        check_keys(value, ("min", "max", "num"), f"grid axis {name}", GridError)
        missing = [k for k in ("min", "max", "num") if k not in value]
        if missing:
            raise GridError(
                f"grid axis {name} needs min, max and num; missing {', '.join(missing)}"
            )
        if not (_number(value["min"]) and _number(value["max"])):
            raise GridError(
                f"grid axis {name}: min and max must be numbers, got "
                f"{value['min']!r} and {value['max']!r}"
            )
        num = value["num"]
        if not isinstance(num, int) or isinstance(num, bool):
            raise GridError(f"grid axis {name}: num must be a whole number, got {num!r}")
        try:
            return Axis(float(value["min"]), float(value["max"]), num)
        except GridError as err:
            raise GridError(f"grid axis {name}: {err}") from None
    if _number(value):
        return float(value)
    raise GridError(f"grid component {name} must be a number or {{min, max, num}}, got {value!r}")
