"""Inverse-kinematics control (IKC): the Jacobian-pseudoinverse baseline.

u = J+ (kK lambda - f). With V = e^T K e / 2, P = J J+ and t the unit null direction of J+,

    Vdot = -lambda^T (f + J u) = -kK |P lambda|^2 - (t^T lambda)(t^T f).

Without drift, or with a drift in range(J), the last term is zero and Vdot <= 0; it is
zero wherever lambda lies in the null space of J+, and IKC stalls there, away from the goal.
A drift with a null component makes Vdot sign-indefinite: no input can cancel that part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import Controller
from nsa.core.compiled import kernel, scratch
from nsa.core.linalg import pinv_mv


@kernel("void(f8[:], f8[:, :], f8[:], f8[:], f8, f8[:])", "(n),(n,m),(n),(n),()->(m)")
def ikc_command(e, J, f, K, kK, u):
    """u = J+ (kK lambda - f) (m,), lambda = K e."""
    r = scratch(len(e))
    for i in range(len(e)):  # loops, not array expressions: each of those allocates
        r[i] = kK * (K[i] * e[i]) - f[i]
    pinv_mv(J, r, u)


@dataclass(frozen=True)
class IKC(Controller):
    name = "ikc"

    def command(self, e, J, f, limits=None):
        return ikc_command.batch(e, J, f, np.asarray(self.K), self.kK)
