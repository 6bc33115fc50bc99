"""Inverse-kinematics control (IKC): the Jacobian-pseudoinverse baseline.

u = J+ (kK lambda - f). With V = e^T K e / 2, Vdot = -kK lambda^T J J+ lambda <= 0, which
is zero wherever lambda lies in the null space of J+: IKC stalls there, away from the goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import Controller
from nsa.control.linalg import bmv, left_pinv


@dataclass(frozen=True)
class IKC(Controller):
    name = "ikc"

    def command(self, e: np.ndarray, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        return bmv(left_pinv(J), self.kK * self.lam(e) - f)
