"""Null-space avoidance (NSA): IKC plus a term that keeps lambda out of the null space of J+.

    u = J+ (kK lambda + kN gamma w - f),    w = (lambda x t) / |lambda x t|,
    gamma = |lambda| sat(t^T lambda / (delta |lambda|)),    sat = clip to [-1, 1].

t is the unit null direction of J+. w is orthogonal to lambda and to t, so it lies in
range(J) and the NSA term does no work on V = e^T K e / 2: with P = J J+,

    Vdot = -kK |P lambda|^2 - (t^T lambda)(t^T f),

the same as IKC's. The last term is the drift's component in the null space, which no
input can cancel; it vanishes without drift or with a drift in range(J). The factor
sat(.) orients t towards lambda (flipping t flips both it and w, so the command does not
depend on the sign the SVD gives t) and fades the term out, continuously, where lambda has
no null component and IKC alone makes progress. docs/method.md derives these choices; the
tests check them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import Controller
from nsa.control.linalg import bdot, bmv, cross, largest_column, left_pinv, null_direction

# The escape cone must stay narrow: inside it the orientation of t towards lambda, which
# the design study shows is what converges, is not applied (docs/method.md).
MAX_SWITCH_ANGLE = 0.1  # rad


def avoidance_direction(lam: np.ndarray, t: np.ndarray) -> np.ndarray:
    """lambda x t (B, n): orthogonal to both, of norm |P lambda| (n = 3 or 7)."""
    return cross(lam, t)


def escape_direction(P: np.ndarray, lam_range: np.ndarray) -> np.ndarray:
    """A unit vector (B, n) in range(J) and orthogonal to P lambda, for the escape switch.

    It is the largest column of the projector onto range(J) minus the line of P lambda, so
    `lambda^T P w = (P lambda)^T w = 0` holds exactly, inside the whole escape cone and not
    only at lambda || t. It comes from projectors alone, so no SVD sign enters it.
    """
    norm = np.linalg.norm(lam_range, axis=-1, keepdims=True)
    p = np.divide(lam_range, norm, out=np.zeros_like(lam_range), where=norm > 0)
    return largest_column(P - p[:, :, None] * p[:, None, :])


# The orientation of t: towards lambda (t^T lambda >= 0, the unicycle's) or away from it.
# Which one converges is a property of the system, the sign of the curvature of J along t
# (docs/method.md, "The orientation of t"), not a free gain.
ORIENTATIONS = {"towards": 1.0, "away": -1.0}


def avoidance_term(
    lam, t, J, J_pinv, orient_band: float, switch_angle: float, orientation: float = 1.0
) -> np.ndarray:
    """gamma w (B, n), the NSA term before J+, for lambda (B, n) and unit null directions t,
    t oriented towards lambda (orientation = 1) or away from it (-1).

    Where lambda is within `switch_angle` of the null line, |P lambda| <= sin(a) |lambda|
    (so lambda x t, of norm |P lambda|, nearly vanishes and w is ill-defined), w switches
    to `escape_direction`. The test is written through P lambda, which exists in every
    dimension; |lambda x t| = |P lambda| in 3-D.
    """
    along = bdot(t, lam)
    lam_range = lam - along[:, None] * t  # P lambda, since I - P = t t^T
    range_norm = np.linalg.norm(lam_range, axis=-1)
    lam_norm = np.linalg.norm(lam, axis=-1)
    trapped = range_norm <= np.sin(switch_angle) * lam_norm
    safe_norm = np.where(trapped, 1.0, lam_norm)
    orient = orientation * np.clip(along / (orient_band * safe_norm), -1.0, 1.0)
    w = avoidance_direction(lam, t) * (orient / np.where(trapped, 1.0, range_norm))[:, None]
    if trapped.any():
        w[trapped] = escape_direction((J @ J_pinv)[trapped], lam_range[trapped])
        w[lam_norm == 0] = 0.0  # at the goal: no term
    return lam_norm[:, None] * w


@dataclass(frozen=True)
class NSA(Controller):
    """`kN` scales the avoidance term; `orient_band` is delta, the width (relative to
    |lambda|) of null component over which the term fades in; `switch_angle` (rad, at most
    MAX_SWITCH_ANGLE) is how close to lambda || t the escape switch takes over;
    `orientation`, "towards" or "away", orients t relative to lambda."""

    kN: float = 3.0
    orient_band: float = 0.1
    switch_angle: float = 1e-9
    orientation: str = "towards"

    name = "nsa"

    def __post_init__(self):
        super().__post_init__()
        if not (
            0 < self.kN < np.inf
            and 0 < self.orient_band <= 1
            and 0 < self.switch_angle <= MAX_SWITCH_ANGLE
        ):
            raise ValueError(
                f"{self.name}: need 0 < kN < inf, 0 < orient_band <= 1 and "
                f"0 < switch_angle <= {MAX_SWITCH_ANGLE}, got {self.params()}"
            )
        if self.orientation not in ORIENTATIONS:
            raise ValueError(
                f"{self.name}: orientation must be one of "
                f"{', '.join(ORIENTATIONS)}, got {self.orientation!r}"
            )

    def target_rate(self, e, J, f):
        """lambda, J+ and r = kK lambda + kN gamma w - f, the state rate NSA asks J u to
        make: NSA commands J+ r; NSA-QP tracks r through J under the limits."""
        lam = self.lam(e)
        J_pinv = left_pinv(J)
        term = avoidance_term(
            lam,
            null_direction(J, J_pinv),
            J,
            J_pinv,
            self.orient_band,
            self.switch_angle,
            ORIENTATIONS[self.orientation],
        )
        return lam, J_pinv, self.kK * lam + self.kN * term - f

    def command(self, e, J, f, limits=None):
        _, J_pinv, r = self.target_rate(e, J, f)
        return bmv(J_pinv, r)
