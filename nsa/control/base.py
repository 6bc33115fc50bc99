"""What every controller is: a batched map from the error and the system's J, f to u.

Controllers know nothing of MuJoCo (the built-in laws are written per point and compiled,
nsa.core.compiled; a plug-in may be batched numpy), so they can be tested on kinematic
models alone. They see only `e = x_d (-) x`, `J(x)`, `f(x)` and the input limits, and
command the input u of `xdot = f(x) + J(x) u`; the system turns u into actuator controls.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import ClassVar, NamedTuple

import numpy as np


class InputLimits(NamedTuple):
    """The actuators' limits as linear inequalities on the input u, batched:

        lo <= G u + c <= hi,

    G (B, nu, m) and c (B, nu) the system's (possibly state-dependent) map from u to
    actuator controls, lo and hi (B, nu) the actuators' admissible controls (+-inf:
    unlimited), per simulation since they may depend on the state (System.control_range).

    `range_gradient` (B, m), where the inputs move joints whose ranges the commands must
    keep (a tail), is the gradient in u of the system's range barrier W (System.
    range_barrier): zero away from the stops, growing without bound at them. A controller
    may lower W with its commands (NSA's `range_gain`: along the level sets of V); None
    where the system has no such joints.
    """

    G: np.ndarray
    c: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    range_gradient: np.ndarray | None = None

    def take(self, index) -> InputLimits:
        """The limits of the points `index` (an index, a slice or indices) alone, batched."""
        index = np.atleast_1d(np.arange(len(self.lo))[index])
        return InputLimits(*(None if a is None else np.asarray(a)[index] for a in self))


def index_pairs(who: str, what: str, value) -> tuple[tuple[int, int], ...]:
    """`value` as a tuple of disjoint pairs of distinct non-negative integers (hashable, as
    a frozen controller's fields are), or ValueError in one line."""
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(p, (list, tuple))
        and len(p) == 2
        and all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in p)
        for p in value
    )
    flat = [i for p in value for i in p] if ok else []
    if not (ok and value and len(set(flat)) == len(flat)):
        raise ValueError(
            f"{who}: {what} must be disjoint pairs of distinct input indices, e.g. "
            f"[[0, 2]], got {value!r}"
        )
    return tuple((int(i), int(j)) for i, j in value)


def index_list(who: str, what: str, value) -> tuple[int, ...]:
    """`value` as a tuple of distinct non-negative integers, or ValueError in one line."""
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in value
    )
    if not (ok and value and len(set(value)) == len(value)):
        raise ValueError(
            f"{who}: {what} must be a list of distinct indices, e.g. [0, 1, 3], got {value!r}"
        )
    return tuple(int(i) for i in value)


@dataclass(frozen=True)
class BaseController:
    """What every controller is: a frozen dataclass of gains with a batched `command`.

    Subclass it (or `Controller`, which adds the error gain K) for a law of your own: fields
    are its gains, numbers or booleans, checked here; `command` is the law. A class outside
    the package runs by its import path (docs/controllers.md).
    """

    name: ClassVar[str]
    # Whether `command` takes the model of the plant as a fifth argument (a planner,
    # nsa.control.mpc): the runner then passes System.prediction's.
    predicts: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__:  # a plug-in without a name: its class name
            cls.name = cls.__name__.lower()

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise ValueError(f"{self.name}: {f.name} must be true or false, got {value!r}")
                continue
            if f.type in ("str", str):
                if not isinstance(value, str):
                    raise ValueError(f"{self.name}: {f.name} must be a string, got {value!r}")
                continue
            if f.metadata.get("check") == "index_pairs":  # optional list of [i, j] pairs
                if value is not None:
                    object.__setattr__(self, f.name, index_pairs(self.name, f.name, value))
                continue
            if f.metadata.get("check") == "index_list":  # optional list of indices
                if value is not None:
                    object.__setattr__(self, f.name, index_list(self.name, f.name, value))
                continue
            values = value if f.name == "K" else [value]
            if f.name == "K" and not isinstance(value, (list, tuple)):
                raise ValueError(f"{self.name}: K must be a list of numbers, got {value!r}")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
                raise ValueError(f"{self.name}: {f.name} must be a number, got {value!r}")

    def params(self) -> dict:
        return asdict(self)

    def command(
        self, e: np.ndarray, J: np.ndarray, f: np.ndarray, limits: InputLimits | None = None
    ) -> np.ndarray:
        """u (B, m) from e (B, n), J (B, n, m) and f (B, n). `limits`, where the caller has
        them, says what the actuators can do; a controller may use them or leave the
        limiting to the runner, which brings every command into range.

        A controller may return (u, events) instead, events a dict of per-point boolean
        flags (B,) of this step (a solver's fallback, say): the runner counts, per point,
        the steps each event was raised, and reports them."""
        raise NotImplementedError

    def check_dimensions(self, n: int, m: int) -> None:
        """ValueError unless the gains fit a system of n states and m inputs."""


@dataclass(frozen=True)
class Controller(BaseController):
    """A controller with a diagonal error gain K: lambda = K e.

    `K` is one gain per state component. `kK` scales the inverse-kinematics term.
    """

    K: tuple[float, ...]
    kK: float = 1.0

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "K", tuple(float(k) for k in self.K))
        if not all(0 < k < np.inf for k in (*self.K, self.kK)):
            raise ValueError(f"{self.name}: gains must be positive and finite, got {self.params()}")

    def check_dimensions(self, n: int, m: int) -> None:
        """ValueError unless the gains fit a system of n states and m inputs."""
        if len(self.K) != n:
            raise ValueError(f"K has {len(self.K)} gains, the state {n} components")

    def lam(self, e: np.ndarray) -> np.ndarray:
        if len(self.K) != e.shape[-1]:
            raise ValueError(f"{self.name}: K has {len(self.K)} gains, the state {e.shape[-1]}")
        return e * np.asarray(self.K)
