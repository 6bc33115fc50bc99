"""The Jacobian-transpose law: the classic gradient (Lyapunov) feedback through J alone, the
baseline of the tailed robot's reorientation (docs/baselines.md cites and derives it).

    u = k J(x)^T e - J^+ f

With V = |e|^2 / 2 and edot = -J u - f near the target (e = x_d (-) x), the first term gives
Vdot = -k |J^T e|^2 <= 0 wherever the drift is cancelled: the error never grows, and it
falls wherever e has a component in J's range. It stalls where J^T e = 0, e orthogonal to
J's range, the set NSA is built to leave. Any n and m: nothing of the system enters but J
and f.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import BaseController
from nsa.core.compiled import kernel
from nsa.core.linalg import inner, pinv_mv


@kernel("void(f8[:], f8[:, :], f8[:], f8, f8[:])", "(n),(n,m),(n),()->(m)")
def jacobian_transpose_command(e, J, f, k, u):
    """u = k J^T e - J+ f (m,)."""
    pinv_mv(J, f, u)
    for i in range(len(u)):
        u[i] = k * inner(J[:, i], e) - u[i]


@dataclass(frozen=True)
class JacobianTranspose(BaseController):
    """Wolovich and Elliott (1984): u = k J^T e (plus the drift's cancellation, -J^+ f)."""

    k: float = 1.0

    name = "jacobian_transpose"

    def __post_init__(self):
        super().__post_init__()
        if not 0 < self.k < np.inf:
            raise ValueError(f"{self.name}: k must be positive and finite, got {self.params()}")

    def command(self, e, J, f, limits=None):
        return jacobian_transpose_command.batch(e, J, f, self.k)
