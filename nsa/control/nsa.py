"""Null-space avoidance (NSA): IKC plus a term that keeps lambda out of the null space of J+.

    u = J+ (kK lambda + kN gamma w - f),    w = (lambda x t) / |lambda x t|,
    gamma = |lambda| sat(t^T lambda / (delta |lambda|)),    sat = clip to [-1, 1].

t is the unit null direction of J+. w is orthogonal to lambda and to t, so it lies in
range(J) and the NSA term leaves Vdot = -kK lambda^T J J+ lambda unchanged; yet it turns
the state so that lambda cannot settle in the null space. The factor sat(.) orients t
towards lambda (flipping t flips both it and w, so the command does not depend on the sign
the SVD gives t) and fades the term out, continuously, where lambda has no null component
and IKC alone makes progress. docs/method.md derives these choices; the tests check them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import Controller
from nsa.control.linalg import bmv, largest_column, left_pinv, null_direction


def avoidance_direction(lam: np.ndarray, t: np.ndarray) -> np.ndarray:
    """lambda x t (B, n): orthogonal to both. The cross product exists in 3-D (and 7-D)."""
    if lam.shape[-1] != 3:
        raise ValueError(
            f"NSA with the cross product needs a 3-D state; this one is {lam.shape[-1]}-D"
        )
    a, b = lam.T, t.T  # written out: np.cross costs three times as much on small batches
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]], axis=-1)


def range_direction(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """A unit vector in range(J), independent of the sign of any SVD factor: the escape
    direction when lambda || t."""
    return largest_column(J @ J_pinv)


def avoidance_term(lam, t, J, J_pinv, orient_band: float, switch_angle: float) -> np.ndarray:
    """gamma w (B, n), the NSA term before J+, for lambda (B, n) and unit null directions t.

    Within `switch_angle` of lambda || t, where lambda x t vanishes and w is undefined, w
    switches to `range_direction`: orthogonal to t, hence to lambda, and in range(J).
    """
    c = avoidance_direction(lam, t)
    c_norm = np.linalg.norm(c, axis=-1)
    lam_norm = np.linalg.norm(lam, axis=-1)
    trapped = c_norm <= np.sin(switch_angle) * lam_norm
    along = np.einsum("bi,bi->b", t, lam)
    orient = np.clip(along / (orient_band * np.where(trapped, 1.0, lam_norm)), -1.0, 1.0)
    w = c * (orient / np.where(trapped, 1.0, c_norm))[:, None]
    if trapped.any():
        w[trapped] = range_direction(J[trapped], J_pinv[trapped])
        w[lam_norm == 0] = 0.0
    return lam_norm[:, None] * w


@dataclass(frozen=True)
class NSA(Controller):
    """`kN` scales the avoidance term; `orient_band` is delta, the width (relative to
    |lambda|) of null component over which the term fades in; `switch_angle` (rad) is how
    close to lambda || t the escape switch takes over."""

    kN: float = 3.0
    orient_band: float = 0.1
    switch_angle: float = 1e-9

    name = "nsa"

    def __post_init__(self):
        super().__post_init__()
        if not (0 < self.kN < np.inf and 0 < self.orient_band <= 1
                and 0 < self.switch_angle < np.pi / 2):
            raise ValueError(f"{self.name}: need 0 < kN < inf, 0 < orient_band <= 1 and "
                             f"0 < switch_angle < pi/2, got {self.params()}")

    def command(self, e: np.ndarray, J: np.ndarray, f: np.ndarray) -> np.ndarray:
        lam = self.lam(e)
        J_pinv = left_pinv(J)
        term = avoidance_term(lam, null_direction(J, J_pinv), J, J_pinv,
                              self.orient_band, self.switch_angle)
        return bmv(J_pinv, self.kK * lam + self.kN * term - f)
