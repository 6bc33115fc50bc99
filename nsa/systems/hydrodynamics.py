"""A hull's hydrodynamic forces from published coefficients, the model's `<numeric>` fields
(models/common/underwater_hydrodynamics.xml says where each comes from).

One model serves two sides that must not be confused:
- the plant: `Hull.of(model, numeric_data)` with each simulation's own coefficients (a
  benchmark may sweep them: the mismatch study), whose `forces` the vehicle applies before
  every physics step on the true velocity through the water;
- the controller: `Hull.of(model)`, the nominal coefficients, whose `forces` the inner
  loops feed forward on their measured velocities.

Forces are in the hull's axes (surge x, sway y, heave z, yaw about z) on the velocity
through the water (u, v, w) and the yaw rate r, the planar terms of Fossen's model
(Prestero's table): X = X_uu u|u| + X_vr v r; Y = Y_vv v|v| + Y_rr r|r| + Y_uv u v + Y_ur
u r; N = N_vv v|v| + N_rr r|r| + N_uv u v + N_ur u r; Z = Z_ww w|w| + Z_uw u w.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.core.compiled import jit
from nsa.core.errors import SpecError

COEFFICIENTS = (
    "X_uu", "X_vr", "Y_vv", "Y_rr", "Y_uv", "Y_ur", "N_vv", "N_rr", "N_uv", "N_ur", "Z_ww", "Z_uw"
)  # fmt: skip


@jit
def hull_forces(c, u, v, w, r) -> tuple[float, float, float, float]:
    """(X, Y, Z, N) of one point at (u, v, w, r): c its coefficients (COEFFICIENTS' order).
    The point's form of the module docstring's sums, which every caller runs (compiled)."""
    X = c[0] * u * abs(u) + c[1] * v * r
    Y = c[2] * v * abs(v) + c[3] * r * abs(r) + c[4] * u * v
    Y = Y + c[5] * u * r
    Z = c[10] * w * abs(w) + c[11] * u * w
    N = c[6] * v * abs(v) + c[7] * r * abs(r) + c[8] * u * v
    N = N + c[9] * u * r
    return X, Y, Z, N


@jit
def row_of(rows, p):
    """Simulation p's row of per-simulation values `rows` (1 or B, ...): its own, or the
    one that all share."""
    return rows[0 if len(rows) == 1 else p]


@jit
def _forces_rows(rows, u, v, w, r, out) -> None:
    """hull_forces of every point into out (4, B); rows (1 or B, 12)."""
    for p in range(len(u)):
        X, Y, Z, N = hull_forces(row_of(rows, p), u[p], v[p], w[p], r[p])
        out[0, p], out[1, p], out[2, p], out[3, p] = X, Y, Z, N


@dataclass(frozen=True)
class Hull:
    """The coefficients: `c` by name, each a float or (B,) where a Batch sweeps them per
    simulation, and `rows` (1 or B, 12), the same in COEFFICIENTS' order, as the per-point
    code reads them."""

    c: dict[str, np.ndarray | float]
    rows: np.ndarray

    @classmethod
    def of(cls, model, numeric_data: np.ndarray | None = None) -> Hull:
        """From `model`'s numeric fields, or from each simulation's (B, nnumericdata)."""
        data = model.numeric_data if numeric_data is None else numeric_data
        c = {}
        for name in COEFFICIENTS:
            try:
                field = model.numeric(name)
            except KeyError:
                raise SpecError(
                    f"the model has no numeric field {name} (a hydrodynamic coefficient)"
                ) from None
            if field.size[0] != 1:
                raise SpecError(f"numeric field {name} must hold one number, not {field.size[0]}")
            c[name] = np.array(data[..., field.adr[0]], dtype=float)
        rows = np.stack(np.broadcast_arrays(*c.values()), axis=-1).reshape(-1, len(c))
        return cls(c, np.ascontiguousarray(rows))

    def forces(self, u, v, w, r) -> tuple[np.ndarray, ...]:
        """(X, Y, Z, N) (B,) each: surge, sway and heave force and yaw moment, hull axes."""
        u, v, w, r = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u, v, w, r)))
        out = np.empty((4, u.size))
        _forces_rows(self.rows, u.ravel(), v.ravel(), w.ravel(), r.ravel(), out)
        return tuple(out.reshape(4, *u.shape))
