"""NSA-QP: the NSA command, posed as a quadratic program that respects the input limits.

    minimise   |J (u - u*)|^2 + eps |u - u*|^2,    u* = J+ r,  r = kK lambda + kN gamma w - f,
    subject to lo <= G u + c <= hi              (the actuators' ranges, through the
                                                 system's map from u to controls)
    and, with `lyapunov`,  lambda^T (f + J u) >= 0     (V never grows: Vdot <= 0).

u* is NSA's command. Since J u* - r = -(I - P) r is orthogonal to range(J), the first term
is |J u - r|^2 less a constant: the QP tracks NSA's state rate r through J, the objective
the seed poses. Centring the regulariser on u* instead of 0 makes the unconstrained
minimiser exactly u*, whatever eps: where no limit binds, NSA-QP is NSA. Where limits
bind, it gives the feasible input whose motion J u is closest to NSA's, rather than NSA's
direction shrunk; docs/method.md derives what that keeps and loses. The Lyapunov row is
linear in u, and u = 0 meets it without drift, so it never makes a driftless problem
infeasible when zero is inside every range.

Solved for the whole batch at once by `qp_solve` (a batched dual active-set method,
validated against Clarabel), or, as a reference, point by point through qpsolvers with any
installed back end (`solver = "clarabel"`). Where a point's QP fails (infeasible, or out of
iterations), its command falls back to the unconstrained NSA command, which the runner then
limits as it does any command; the step is reported as the event `qp_fallback`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import InputLimits
from nsa.control.nsa import NSA
from nsa.control.qp_solve import Status, solve
from nsa.core.linalg import bdot, bmv

BIG = 1e30  # stands for an unlimited bound: finite, so the solver's arithmetic stays finite


def limit_rows(limits: InputLimits) -> tuple[np.ndarray, np.ndarray]:
    """The limits as A u <= b: A (B, 2 nu, m), b (B, 2 nu), from lo <= G u + c <= hi."""
    lo = np.where(np.isfinite(limits.lo), limits.lo, -BIG)
    hi = np.where(np.isfinite(limits.hi), limits.hi, BIG)
    A = np.concatenate([limits.G, -limits.G], axis=1)
    b = np.concatenate([hi - limits.c, limits.c - lo], axis=1)
    return A, b


# Below this fraction of |lambda| |J|, lambda^T J is rounding: lambda lies on the null line
# of J+ (the trap), where the row's direction would be noise.
ROUNDING = np.sqrt(np.finfo(float).eps)


def lyapunov_row(lam: np.ndarray, J: np.ndarray) -> np.ndarray:
    """a (B, m) of the row a u <= lambda^T f that keeps Vdot = -lambda^T (f + J u) <= 0:
    a = -lambda^T J, or zero where it is rounding (ROUNDING). There no input changes V to
    first order, and a row of noise would be a halfspace through u = 0 in a random
    direction, cutting into NSA's escape; a zero row constrains nothing (qp_solve: it is
    met where lambda^T f >= 0, infeasible elsewhere, as it is exactly)."""
    a = -np.einsum("bi,bij->bj", lam, J)
    size = np.linalg.norm(lam, axis=-1) * np.sqrt(np.einsum("bij,bij->b", J, J))
    return np.where((np.linalg.norm(a, axis=-1) <= ROUNDING * size)[:, None], 0.0, a)


def solve_per_point(H, g, A, b, solver: str) -> tuple[np.ndarray, np.ndarray]:
    """The same QPs, one by one, through qpsolvers with the back end `solver` (the
    reference path: milliseconds per point, where the batched solver takes microseconds).
    Rows that stand for an unlimited bound are left out. Returns u (B, m), solved (B,)."""
    import qpsolvers  # only when asked for: it is slow to import

    u = np.zeros(g.shape)
    solved = np.zeros(len(g), dtype=bool)
    for i in range(len(g)):  # a Python loop over the batch, by design: the reference
        keep = b[i] < BIG / 2
        x = qpsolvers.solve_qp(H[i], g[i], A[i][keep], b[i][keep], solver=solver)
        if x is not None and np.isfinite(x).all():
            u[i], solved[i] = x, True
    return u, solved


def qp_backends() -> list[str]:
    """What `solver` may name: the batched solver, or an installed qpsolvers back end."""
    import qpsolvers

    return ["batched", *qpsolvers.available_solvers]


@dataclass(frozen=True)
class NSAQP(NSA):
    """NSA's gains, plus `eps` (the input regulariser, relative to |J|^2), `lyapunov`
    (whether to add the row that keeps Vdot <= 0) and `solver`: "batched" (the default, the
    whole batch at once in numpy) or the name of any installed qpsolvers back end, e.g.
    "clarabel", solved point by point as a reference."""

    eps: float = 1e-6
    lyapunov: bool = True
    solver: str = "batched"

    name = "nsa_qp"

    def __post_init__(self):
        super().__post_init__()
        if not (0 < self.eps < 1):
            raise ValueError(f"{self.name}: need 0 < eps < 1, got {self.eps}")
        if self.solver != "batched" and self.solver not in qp_backends():
            raise ValueError(
                f"{self.name}: solver must be one of "
                f"{', '.join(qp_backends())}, got {self.solver!r}"
            )

    def command(self, e, J, f, limits=None):
        lam, unconstrained = self.lam(e), super().command(e, J, f, limits)
        if limits is None:
            return unconstrained
        JT = np.swapaxes(J, -1, -2)
        m = J.shape[-1]
        scale = np.einsum("bij,bij->b", J, J) / m  # eps relative to J's size
        H = 2.0 * (JT @ J + self.eps * scale[:, None, None] * np.eye(m))
        g = -bmv(H, unconstrained)
        A, b = limit_rows(limits)
        if self.lyapunov:  # -lambda^T J u <= lambda^T f
            A = np.concatenate([A, lyapunov_row(lam, J)[:, None, :]], axis=1)
            b = np.concatenate([b, bdot(lam, f)[:, None]], axis=1)
        bad_input = ~(np.isfinite(H).all(axis=(1, 2)) & np.isfinite(g).all(axis=1))
        H = np.where(bad_input[:, None, None], np.eye(m), H)
        g = np.where(bad_input[:, None], 0.0, g)
        if self.solver == "batched":
            u, status = solve(H, g, A, b)
            solved = status == Status.SOLVED
        else:
            u, solved = solve_per_point(
                H, g, np.broadcast_to(A, (len(g), *A.shape[-2:])), b, self.solver
            )
        failed = ~solved | bad_input
        u = np.where(failed[:, None], unconstrained, u)  # the runner limits it as usual
        return u, {"qp_fallback": failed & ~bad_input}
