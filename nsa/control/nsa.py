"""Null-space avoidance (NSA): IKC plus a term that keeps lambda out of the null space of J+.

    u = J+ (kK lambda + kN gamma w - f),   w = (lambda x t') / |lambda x t'|,

t' is the null direction t of J+ oriented so that t'^T lambda >= 0, and gamma = |lambda|.
w is orthogonal to lambda and to t, so it lies in range(J) and the NSA term leaves
Vdot = -kK lambda^T J J+ lambda unchanged; yet it turns the state so that lambda cannot
settle in the null space. docs/method.md derives these choices; the tests check them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import Controller
from nsa.control.linalg import bmv, left_pinv, null_direction


def avoidance_direction(lam: np.ndarray, t: np.ndarray) -> np.ndarray:
    """lambda x t (B, n): orthogonal to both. The cross product exists in 3-D (and 7-D)."""
    if lam.shape[-1] != 3:
        raise ValueError(
            f"NSA with the cross product needs a 3-D state; this one is {lam.shape[-1]}-D"
        )
    return np.cross(lam, t)


def range_direction(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """A unit vector in range(J), chosen without reference to the sign of any SVD factor:
    the largest column of the projector J J+. The escape direction when lambda || t."""
    P = J @ J_pinv
    col = np.argmax(np.einsum("bij,bij->bj", P, P), axis=-1)
    p = np.take_along_axis(P, col[:, None, None], axis=-1)[..., 0]
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


@dataclass(frozen=True)
class NSA(Controller):
    """`kN` scales the avoidance term; within `switch_angle` (rad) of lambda || t, where
    lambda x t vanishes, w switches to a fixed direction of range(J)."""

    kN: float = 3.0
    switch_angle: float = 1e-9
    orient_width: float = 1e-9

    name = "nsa"

    def __post_init__(self):
        super().__post_init__()
        if self.kN <= 0 or not 0 < self.switch_angle < np.pi / 2:
            raise ValueError(f"{self.name}: need kN > 0 and 0 < switch_angle < pi/2")

    def avoidance(self, lam: np.ndarray, J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
        """gamma w (B, n): the avoidance term before J+, invariant to the sign of t."""
        t = null_direction(J, J_pinv)
        c = avoidance_direction(lam, t)
        c_norm = np.linalg.norm(c, axis=-1)
        lam_norm = np.linalg.norm(lam, axis=-1)
        trapped = c_norm <= np.sin(self.switch_angle) * lam_norm
        # Orient t towards lambda: sign(t^T lambda) cancels the arbitrary sign of t. On
        # t^T lambda = 0, lambda lies in range(J), no orientation is preferred and the term
        # is off (sign 0), so that the command stays unique.
        along = np.einsum("bi,bi->b", t, lam)
        orient = np.clip(along / (self.orient_width * np.maximum(lam_norm, 1e-300)), -1, 1)
        w = c * (orient / np.where(trapped, 1.0, c_norm))[:, None]
        if trapped.any():
            w[trapped] = range_direction(J[trapped], J_pinv[trapped])
            w[lam_norm == 0] = 0.0
        return lam_norm[:, None] * w

    def command(self, e: np.ndarray, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        lam = self.lam(e)
        J_pinv = left_pinv(J)
        return bmv(J_pinv, self.kK * lam + self.kN * self.avoidance(lam, J, J_pinv) - f)
