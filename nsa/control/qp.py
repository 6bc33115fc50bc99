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

Each point's QP is posed (`qp_problem`) and solved (`qp_solve.dual_active_set`, a dual
active-set method validated against Clarabel) in one compiled per-point law,
`nsa_qp_command`, which serves one point and a batch alike; as a reference the same QPs
can go point by point through qpsolvers with any installed back end (`solver =
"clarabel"`). Where a point's QP fails (infeasible, or out of iterations), its command
falls back to the unconstrained NSA command, which the runner then limits as it does any
command; the step is reported as the event `qp_fallback`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nsa.control.base import InputLimits
from nsa.control.nsa import NSA, nsa_command
from nsa.control.qp_solve import DEP_TOL, FEAS_TOL, SOLVED, default_passes, dual_active_set
from nsa.core.compiled import flag_scratch, index_scratch, jit, kernel, scratch
from nsa.core.linalg import inner

BIG = 1e30  # stands for an unlimited bound: finite, so the solver's arithmetic stays finite

# Below this fraction of |lambda| |J|, lambda^T J is rounding: lambda lies on the null line
# of J+ (the trap), where the row's direction would be noise.
ROUNDING = float(np.sqrt(np.finfo(float).eps))


@jit
def qp_problem(lam, J, f, u_star, G, c, lo, hi, eps, lyapunov, H, g, A, b):
    """NSA-QP's QP for one point as 0.5 u^T H u + g^T u subject to A u <= b:

        H = 2 (J^T J + eps s I),  s = |J|^2 / m (eps relative to J's size),  g = -H u*,

    the limits lo <= G u + c <= hi as the rows [G; -G] u <= [hi - c; c - lo] (an infinite
    bound as BIG), and, with `lyapunov`, the row -lambda^T J u <= lambda^T f, which keeps
    Vdot = -lambda^T (f + J u) <= 0. That row is zero where lambda^T J is rounding (below
    ROUNDING |lambda| |J|): there no input changes V to first order, and a row of noise
    would be a halfspace through u = 0 in a random direction, cutting into NSA's escape;
    a zero row constrains nothing (met where lambda^T f >= 0, infeasible elsewhere, as it
    is exactly). A (p, m) and b (p,) have p = 2 k + lyapunov rows."""
    n, m = J.shape
    k = len(c)
    size = 0.0  # |J|^2
    for r in range(n):
        for i in range(m):
            size += J[r, i] * J[r, i]
    for i in range(m):
        for j in range(m):
            H[i, j] = inner(J[:, i], J[:, j])
        H[i, i] += eps * (size / m)
        for j in range(m):
            H[i, j] *= 2.0
    for i in range(m):
        g[i] = 0.0
        for j in range(m):
            g[i] -= H[i, j] * u_star[j]
    for a in range(k):
        for i in range(m):
            A[a, i], A[k + a, i] = G[a, i], -G[a, i]
        b[a] = (hi[a] if np.isfinite(hi[a]) else BIG) - c[a]
        b[k + a] = c[a] - (lo[a] if np.isfinite(lo[a]) else -BIG)
    if lyapunov:
        for i in range(m):
            A[2 * k, i] = 0.0
            for r in range(n):
                A[2 * k, i] -= lam[r] * J[r, i]
        row = inner(A[2 * k], A[2 * k])
        if np.sqrt(row) <= ROUNDING * np.sqrt(inner(lam, lam)) * np.sqrt(size):
            A[2 * k, :] = 0.0
        b[2 * k] = inner(lam, f)


@jit
def _finite(a):
    """Whether every entry of the array a is finite."""
    for x in a.ravel():
        if not np.isfinite(x):
            return False
    return True


@kernel(
    "void(f8[:], f8[:, :], f8[:], f8[:], f8[:], f8, f8, f8, f8, f8, f8, f8[:, :], "
    "f8[:, :, :], b1, f8[:, :], f8[:], f8[:], f8[:], f8, b1, f8[:], b1[:])",
    "(n),(n,m),(n),(m),(n),(),(),(),(),(),(),(m,m),(n,n,n),(),(k,m),(k),(k),(k),(),()->(m),()",
)
def nsa_qp_command(
    e,
    J,
    f,
    grad_W,
    K,
    kK,
    kN,
    orient_band,
    switch_angle,
    orientation,
    range_gain,
    omega,
    table,
    skew,
    G,
    c,
    lo,
    hi,
    eps,
    lyapunov,
    u,
    fallback,
):
    """NSA-QP's u (m,) for one point: NSA's command u* (`nsa_command`, its gains as there)
    tracked through J under the limits lo <= G u + c <= hi (`qp_problem`), solved by the
    dual active set from a cold start; u* where the QP fails, `fallback` then set. A
    point whose QP is not finite (a singular J: u* is NaN) keeps u* and is no fallback:
    the runner fails it as it does NSA's."""
    n, m = J.shape
    p = 2 * len(c) + (1 if lyapunov else 0)
    u_star, lam = scratch(m), scratch(n)
    nsa_command(
        e,
        J,
        f,
        grad_W,
        K,
        kK,
        kN,
        orient_band,
        switch_angle,
        orientation,
        range_gain,
        omega,
        table,
        skew,
        u_star,
    )
    for i in range(n):
        lam[i] = K[i] * e[i]
    H, g, A, b = scratch((m, m)), scratch(m), scratch((p, m)), scratch(p)
    qp_problem(lam, J, f, u_star, G, c, lo, hi, eps, lyapunov, H, g, A, b)
    fallback[0] = False
    if not (_finite(H) and _finite(g)):
        u[:] = u_star
        return
    mult, warm, active = scratch(p), flag_scratch(p), flag_scratch(p)
    status, passes = index_scratch(1), index_scratch(1)
    warm[:] = False
    dual_active_set(
        H,
        g,
        A,
        b,
        warm,
        default_passes(m, p),
        FEAS_TOL,
        DEP_TOL,
        u,
        mult,
        active,
        status,
        passes,
    )
    if status[0] != SOLVED:  # the runner limits it as usual
        u[:] = u_star
        fallback[0] = True


def problems(lam, J, f, u_star, limits: InputLimits, eps: float, lyapunov: bool) -> tuple:
    """H, g, A, b of every point's QP (`qp_problem`), stacked, for the reference path."""
    B, m, k = len(J), J.shape[-1], limits.G.shape[-2]
    p = 2 * k + lyapunov
    H, g, A, b = np.empty((B, m, m)), np.empty((B, m)), np.empty((B, p, m)), np.empty((B, p))
    G, c, lo, hi = (
        np.broadcast_to(a, (B, *np.shape(a)[-d:])) for a, d in zip(limits[:4], (2, 1, 1, 1))
    )
    for i in range(B):
        qp_problem(
            lam[i],
            J[i],
            f[i],
            u_star[i],
            G[i],
            c[i],
            lo[i],
            hi[i],
            eps,
            lyapunov,
            H[i],
            g[i],
            A[i],
            b[i],
        )
    return H, g, A, b


def solve_per_point(H, g, A, b, solver: str) -> tuple[np.ndarray, np.ndarray]:
    """The same QPs, one by one, through qpsolvers with the back end `solver` (the
    reference path: milliseconds per point, where the compiled solver takes microseconds).
    Rows that stand for an unlimited bound are left out; a QP that is not finite is not
    solved. Returns u (B, m), solved (B,)."""
    import qpsolvers  # only when asked for: it is slow to import

    u = np.zeros(g.shape)
    solved = np.zeros(len(g), dtype=bool)
    for i in range(len(g)):  # a Python loop over the batch, by design: the reference
        if not (np.isfinite(H[i]).all() and np.isfinite(g[i]).all()):
            continue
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
    (whether to add the row that keeps Vdot <= 0) and `solver`: "batched" (the default: the
    compiled law `nsa_qp_command`, run over the batch) or the name of any installed
    qpsolvers back end, e.g. "clarabel", solved point by point as a reference."""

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
        if limits is None:
            return super().command(e, J, f)
        n, m = J.shape[-2:]
        grad = np.zeros(m) if limits.range_gradient is None else limits.range_gradient
        gains = (*self.rate_gains(), self.range_gain, *self.forms(n, m))
        if self.solver == "batched":
            u, fallback = nsa_qp_command.batch(
                e,
                J,
                f,
                grad,
                *gains,
                limits.G,
                limits.c,
                limits.lo,
                limits.hi,
                self.eps,
                self.lyapunov,
            )
            return u, {"qp_fallback": fallback}
        unconstrained = nsa_command.batch(e, J, f, grad, *gains)
        H, g, A, b = problems(self.lam(e), J, f, unconstrained, limits, self.eps, self.lyapunov)
        finite = np.isfinite(H).all(axis=(1, 2)) & np.isfinite(g).all(axis=1)
        u, solved = solve_per_point(H, g, A, b, self.solver)
        failed = ~solved & finite  # a QP that is not finite keeps u*, as in the law
        return np.where(solved[:, None], u, unconstrained), {"qp_fallback": failed}
