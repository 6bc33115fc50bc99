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

from nsa.core.errors import SpecError

COEFFICIENTS = (
    "X_uu", "X_vr", "Y_vv", "Y_rr", "Y_uv", "Y_ur", "N_vv", "N_rr", "N_uv", "N_ur", "Z_ww", "Z_uw"
)  # fmt: skip


@dataclass(frozen=True)
class Hull:
    """The coefficients, each a float or (B,) where a Batch sweeps them per simulation."""

    c: dict[str, np.ndarray | float]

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
        return cls(c)

    def forces(self, u, v, w, r) -> tuple[np.ndarray, ...]:
        """(X, Y, Z, N): surge, sway and heave force and yaw moment, hull axes."""
        c = self.c
        X = c["X_uu"] * u * np.abs(u) + c["X_vr"] * v * r
        Y = c["Y_vv"] * v * np.abs(v) + c["Y_rr"] * r * np.abs(r) + c["Y_uv"] * u * v
        Y = Y + c["Y_ur"] * u * r
        Z = c["Z_ww"] * w * np.abs(w) + c["Z_uw"] * u * w
        N = c["N_vv"] * v * np.abs(v) + c["N_rr"] * r * np.abs(r) + c["N_uv"] * u * v
        N = N + c["N_ur"] * u * r
        return X, Y, Z, N
