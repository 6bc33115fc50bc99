"""Dual active-set solver for tiny dense strictly convex QPs, per point and compiled.

    minimise 0.5 u^T H u + g^T u   subject to   A u <= b,      per batch point,

H (B, m, m) SPD, g (B, m), A (B, p, m) or (p, m) shared, b (B, p). Built for m <= ~8 and
p <= ~20 (actuator limits mapped to the input), solved for a whole batch per physics step.

The method is Goldfarb-Idnani's dual active set, written in the dual. With H = L L^T,
W = L^-1 and V = W A^T (columns v_i), any multipliers lambda give u = u0 - W^T V lambda
(u0 = -H^-1 g, the unconstrained optimum) and slacks s = A u - b = s0 - V^T V lambda.
Each iteration takes the most violated constraint q and moves lambda along e_q - r, where
r holds the coefficients of v_q on the working set's columns: either q's slack reaches
zero and q joins (full step), or an active multiplier reaches zero and leaves (partial
step). z = v_q - V_W r, the part of v_q orthogonal to the working set, gives the slack
change V^T z per unit step and the curvature sigma = |z|^2.

At most m constraints are active (independent rows of A), so the working set lives in m
slots, and the inverse S = (V_W^T V_W)^-1 (slots x slots) is kept by rank-one updates: an
iteration is a few small products, no factorisation. One point's solve is one compiled
function (`dual_active_set`, a `kernel`: the same code serves one point and a batch, each
point iterating as long as it needs and no longer), its temporaries on the stack.

Dual feasibility (lambda >= 0) holds throughout, so a point stops exactly when it is primal
feasible, and is infeasible when a violated constraint is a combination of the active ones
with no multiplier left to drop. A warm start is the previous step's active set, kept
where its multipliers come out non-negative (a dual-feasible start), dropped elsewhere.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from nsa.core.compiled import index_scratch, jit, kernel, scratch
from nsa.core.linalg import inner, matvec


class Status(IntEnum):
    SOLVED = 0
    INFEASIBLE = 1
    MAX_ITER = 2
    NOT_CONVEX = 3  # H is not positive definite to rounding: nothing is solved


SOLVED, INFEASIBLE, MAX_ITER, NOT_CONVEX = (int(s) for s in Status)  # for the compiled code
EPS = float(np.finfo(float).eps)


class QPResult(NamedTuple):
    u: np.ndarray  # (B, m) minimiser (for unfinished points: the last dual iterate's u)
    lam: np.ndarray  # (B, p) multipliers, >= 0, zero outside `active`
    active: np.ndarray  # (B, p) bool working set at exit: pass back as `warm` next step
    status: np.ndarray  # (B,) Status codes
    iterations: int  # loop passes for the slowest point


# Violations below feas_tol (relative to |a_i| (1 + |u0|)) count as satisfied. A
# constraint whose part orthogonal to the working set has |z|^2 below dep_tol |v_q|^2 is
# treated as dependent on it: adding it would make the working set's system singular.
FEAS_TOL = 1e-10
DEP_TOL = 1e-12


def solve(H, g, A, b, **kw) -> tuple[np.ndarray, np.ndarray]:
    """u (B, m) and status (B,) of Status codes; keywords as in `solve_full`."""
    res = solve_full(H, g, A, b, **kw)
    return res.u, res.status


def solve_full(
    H,
    g,
    A,
    b,
    warm=None,
    max_iter: int | None = None,
    feas_tol: float = FEAS_TOL,
    dep_tol: float = DEP_TOL,
) -> QPResult:
    """The QPs of a batch, each point by `dual_active_set`; `warm` (B, p) the working sets
    to start from (a previous step's `active`), `max_iter` the passes a point may take."""
    H, g, b = np.asarray(H, float), np.asarray(g, float), np.asarray(b, float)
    A = np.asarray(A, float)
    m, p = g.shape[-1], b.shape[-1]
    max_iter = default_passes(m, p) if max_iter is None else max_iter
    warm = np.zeros(p, dtype=bool) if warm is None else np.asarray(warm, dtype=bool)
    u, lam, active, status, passes = dual_active_set.batch(
        H, g, A, b, warm, max_iter, feas_tol, dep_tol
    )
    return QPResult(u, lam, active, status.astype(np.int8), int(passes.max(initial=0)))


@jit
def default_passes(m, p):
    """The passes a point may take by default: GI needs a few per active constraint in
    practice; the bound only guards against cycling in degenerate cases, which is then
    reported as MAX_ITER."""
    return 3 * (p + m) + 10


@jit
def _inverse_cholesky(H, W):
    """W <- L^-1 (m, m), lower triangular, for H = L L^T; whether H is positive definite
    to rounding (every pivot above m eps times H's largest diagonal entry)."""
    m = H.shape[0]
    L = scratch((m, m))
    tiny = 0.0
    for i in range(m):
        tiny = max(tiny, m * EPS * H[i, i])
    for j in range(m):
        for i in range(j, m):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > tiny:  # NaN too
                    return False
                L[j, j] = np.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for i in range(m):  # row i of L W = I, by forward substitution
        for c in range(m):
            W[i, c] = 0.0
        W[i, i] = 1.0 / L[i, i]
        for c in range(i):
            s = 0.0
            for k in range(c, i):
                s += L[i, k] * W[k, c]
            W[i, c] = -s / L[i, i]
    return True


@jit
def _direction(V, S, slot, q, r, z):
    """For constraint q: r (k,) = S V_W^T v_q, z (m,) = v_q - V_W r; returns sigma = |z|^2
    and |v_q|^2 (the scale of the dependence test). Empty slots (index p) count as zero."""
    m, p = V.shape
    k = len(slot)
    y = scratch(k)
    for i in range(k):
        y[i] = inner(V[:, slot[i]], V[:, q]) if slot[i] < p else 0.0
    matvec(S, y, r)
    for c in range(m):
        z[c] = V[c, q]
        for i in range(k):
            if slot[i] < p:
                z[c] -= V[c, slot[i]] * r[i]
    return inner(z, z), inner(V[:, q], V[:, q])


@jit
def _slacks(V, slot, s0, lam_slots, s):
    """s (p,) <- s0 - V^T V_W lam_slots: the slacks at the slots' multipliers."""
    m, p = V.shape
    x = scratch(m)
    for c in range(m):
        x[c] = 0.0
        for i in range(len(slot)):
            if slot[i] < p:
                x[c] += V[c, slot[i]] * lam_slots[i]
    for j in range(p):
        s[j] = s0[j]
        for c in range(m):
            s[j] -= V[c, j] * x[c]


@jit
def _add(S, r, sigma, j):
    """S += w w^T / sigma, w = r with -1 in slot j: S of the working set with the new
    constraint in slot j (the block inverse)."""
    r[j] = -1.0
    for a in range(len(r)):
        for c in range(len(r)):
            S[a, c] += (r[a] / sigma) * r[c]


@jit
def _drop(S, j):
    """S -= S_j S_j^T / S_jj: S of the working set without slot j."""
    k = S.shape[0]
    w = scratch(k)
    for a in range(k):
        w[a] = S[a, j]
    c = -1.0 / w[j]
    for a in range(k):
        for b in range(k):
            S[a, b] += (c * w[a]) * w[b]


@kernel(
    "void(f8[:, :], f8[:], f8[:, :], f8[:], b1[:], i8, f8, f8, f8[:], f8[:], b1[:], i8[:], i8[:])",
    "(m,m),(m),(p,m),(p),(p),(),(),()->(m),(p),(p),(),()",
)
def dual_active_set(H, g, A, b, warm, max_iter, feas_tol, dep_tol, u, lam, active, status, passes):
    """One point's QP: u (m,), multipliers lam (p,), the working set `active` (p,), its
    Status and the passes it took, from the working set `warm` (p,) (none: cold)."""
    m, p = len(g), len(b)
    k = min(m, p)
    W, V = scratch((m, m)), scratch((m, p))
    Wg, u0, s0, scale, s = scratch(m), scratch(m), scratch(p), scratch(p), scratch(p)
    S, slam, r, z = scratch((k, k)), scratch(k), scratch(k), scratch(m)
    slot = index_scratch(k)  # a constraint per slot; p: empty
    for i in range(p):
        lam[i] = 0.0
        active[i] = False
    passes[0] = 0
    if not _inverse_cholesky(H, W):
        u[:] = np.nan
        status[0] = NOT_CONVEX
        return
    for j in range(p):  # V = W A^T
        for c in range(m):
            V[c, j] = inner(W[c], A[j])
    matvec(W, g, Wg)
    size = 0.0
    for c in range(m):  # u0 = -W^T W g
        u0[c] = 0.0
        for i in range(m):
            u0[c] -= W[i, c] * Wg[i]
        size += u0[c] * u0[c]
    size = np.sqrt(size)
    impossible = False  # a zero row with b < 0: no u meets it
    for j in range(p):  # s0 = A u0 - b; slacks compared after scaling by 1/(|a_j| (1 + |u0|))
        s0[j] = -b[j]
        row = 0.0
        for c in range(m):
            s0[j] -= V[c, j] * Wg[c]
            row += A[j, c] * A[j, c]
        # a zero row (0 <= b_j) is no constraint on u: scale 0 leaves it out of the loop,
        # which can neither satisfy it nor violate it
        scale[j] = 0.0 if row == 0.0 else 1.0 / (np.sqrt(row) * (1.0 + size))
        impossible |= row == 0.0 and b[j] < 0.0
    for i in range(k):
        slot[i] = p
        slam[i] = 0.0
        for c in range(k):
            S[i, c] = 0.0
    count = 0
    for j in range(p):
        count += warm[j]
    if 0 < count <= k:  # the warm set's constraints added one by one, kept if dual feasible
        kept = True
        for q in range(p):
            if warm[q]:
                j = 0
                while slot[j] < p:
                    j += 1
                sigma, vq2 = _direction(V, S, slot, q, r, z)
                if not sigma > dep_tol * vq2:
                    kept = False
                    break
                _add(S, r, sigma, j)
                slot[j] = q
        if kept:
            for i in range(k):
                slam[i] = 0.0
                for c in range(k):
                    if slot[c] < p:
                        slam[i] += S[i, c] * s0[slot[c]]
                kept &= slam[i] >= 0.0
        if kept:
            for q in range(p):
                active[q] = warm[q]
        else:
            for i in range(k):
                slot[i] = p
                slam[i] = 0.0
                for c in range(k):
                    S[i, c] = 0.0
    _slacks(V, slot, s0, slam, s)

    state = MAX_ITER
    q, lq = -1, 0.0  # the constraint being added, and its multiplier so far
    feasible = infeasible = False
    while passes[0] < max_iter:
        if q < 0:  # the most violated constraint, or none: solved
            best, worst = 0, -np.inf
            for j in range(p):
                viol = -np.inf if active[j] else s[j] * scale[j]
                if viol > worst:
                    best, worst = j, viol
            if not worst > feas_tol:
                feasible = True
                break
            q = best
        passes[0] += 1
        sigma, vq2 = _direction(V, S, slot, q, r, z)
        free = 0
        while free < k and slot[free] < p:
            free += 1
        t_full = np.inf
        if free < k and sigma > dep_tol * vq2:
            t_full = s[q] / sigma
        t_part, j = np.inf, 0
        for i in range(k):
            if slot[i] < p and r[i] > 0.0:  # empty slots' r is only round-off
                ratio = slam[i] / r[i]
                if ratio < t_part:
                    t_part, j = ratio, i
        if t_full == np.inf and t_part == np.inf:
            infeasible = True
            break
        t = min(t_full, t_part)
        for i in range(k):
            slam[i] -= t * r[i]
        lq += t
        for c in range(p):  # the slacks fall by t V^T z
            s[c] -= t * inner(V[:, c], z)
        if t_full <= t_part:  # q's slack reaches zero: q joins in slot `free`
            _add(S, r, sigma, free)
            active[q] = True
            slot[free] = q
            slam[free] = lq
            q, lq = -1, 0.0
        else:  # a multiplier reaches zero: slot j leaves
            _drop(S, j)
            active[slot[j]] = False
            slot[j] = p
            slam[j] = 0.0
        for i in range(k):  # round-off only: they stay >= 0 by construction
            slam[i] = max(slam[i], 0.0)
    if feasible or infeasible:
        state = INFEASIBLE if infeasible else SOLVED
        # One refinement of the multipliers on the final working set: the rank-one
        # updates of S leave KKT residuals ~1e-11; this takes them to ~1e-13.
        _slacks(V, slot, s0, slam, s)
        for i in range(k):
            for c in range(k):
                if slot[c] < p:
                    slam[i] += S[i, c] * s[slot[c]]
    for i in range(k):
        if slot[i] < p:
            lam[slot[i]] = max(slam[i], 0.0)
    matvec(V, lam, Wg)  # u = u0 - W^T V lam
    for c in range(m):
        u[c] = u0[c]
        for i in range(m):
            u[c] -= W[i, c] * Wg[i]
    status[0] = INFEASIBLE if impossible else state
