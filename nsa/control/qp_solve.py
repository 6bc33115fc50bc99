"""Batched dual active-set solver for tiny dense strictly convex QPs.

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
iteration is a few batched products on (B, m, p) arrays, no factorisation. numpy's
batched solvers cost about a microsecond per tiny matrix, which would dominate at B = 2000.

Points finish at different iterations; the loop runs only on the unfinished ones. Dual
feasibility (lambda >= 0) holds throughout, so a point stops exactly when it is primal
feasible, and is infeasible when a violated constraint is a combination of the active ones
with no multiplier left to drop. A warm start is the previous step's active set, kept
where its multipliers come out non-negative (a dual-feasible start), dropped elsewhere.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np


class Status(IntEnum):
    SOLVED = 0
    INFEASIBLE = 1
    MAX_ITER = 2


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
    H, g, b = np.asarray(H, float), np.asarray(g, float), np.asarray(b, float)
    A = np.asarray(A, float)
    B, m = g.shape
    p = b.shape[-1]
    if max_iter is None:
        # GI needs a few passes per active constraint in practice; the bound only guards
        # against cycling in degenerate cases, which is then reported as MAX_ITER.
        max_iter = 3 * (p + m) + 10
    W = _inverse_cholesky(H)
    # V (B, m, p); a shared A is one BLAS call (numpy's batched matmul of tiny matrices
    # is several times slower).
    V = np.tensordot(W, A, axes=([2], [1])) if A.ndim == 2 else W @ np.swapaxes(A, -1, -2)
    Wg = _mv(W, g)
    s0 = -np.einsum("...mp,...m->...p", V, Wg) - b  # A u0 - b
    u0 = -_mv(np.swapaxes(W, -1, -2), Wg)
    # Slacks are compared with feas_tol after scaling by 1 / (|a_i| (1 + |u0|)). A zero
    # row (0 <= b_i) is no constraint on u: scale 0 leaves it out of the loop, which can
    # neither satisfy it nor violate it; where b_i < 0 the point is infeasible, whatever u.
    u0_norm = np.sqrt(np.einsum("bi,bi->b", u0, u0))
    row_norm = np.broadcast_to(np.linalg.norm(A, axis=-1), b.shape)
    zero_row = row_norm == 0.0
    with np.errstate(divide="ignore"):
        scale = np.where(zero_row, 0.0, 1.0 / (row_norm * (1.0 + u0_norm)[:, None]))
    vq2 = np.einsum("bmp,bmp->bp", V, V)  # |v_i|^2 = (A H^-1 A^T)_ii

    state = _State.cold(V, s0, min(m, p))
    if warm is not None:
        warm = np.broadcast_to(np.asarray(warm, bool), (B, p))
        hot = np.flatnonzero(warm.any(axis=-1))  # only these pay for the warm start
        if hot.size:
            state.set(hot, _State.warm(V[hot], s0[hot], warm[hot], min(m, p), dep_tol))

    status = np.full(B, Status.MAX_ITER, dtype=np.int8)
    lam = np.zeros((B, p))
    active = np.zeros((B, p), bool)
    # Only points that violate a constraint at their start enter the loop.
    todo = np.any(~state.active & (state.s * scale > feas_tol), axis=-1)
    if warm is not None:  # the points that leave now are either cold (lambda = 0) or warm
        lam[:], active[:] = state.outputs()
    status[~todo] = Status.SOLVED
    it = 0
    if todo.any():
        idx = np.flatnonzero(todo)
        it = _dual_loop(
            state.take(idx),
            s0[idx],
            scale[idx],
            vq2[idx],
            idx,
            lam,
            active,
            status,
            feas_tol,
            max_iter,
            dep_tol,
        )
    u = u0 - _mv(np.swapaxes(W, -1, -2), _mv(V, lam))
    status[(zero_row & (b < 0.0)).any(axis=-1)] = Status.INFEASIBLE
    return QPResult(u, lam, active, status, it)


class _State:
    """The dual iterate of n points: V (n, m, p), slacks s (n, p), working set in k slots
    (slot (n, k) constraint index, p = empty), S (n, k, k), slot multipliers lam (n, k)."""

    def __init__(self, V, s, slot, S, lam, active):
        self.V, self.s, self.slot, self.S, self.lam = V, s, slot, S, lam
        self.active = active  # (n, p) bool, the same set as `slot`, kept for cheap masks

    @classmethod
    def cold(cls, V, s0, k):
        n, _, p = V.shape
        return cls(
            V,
            s0.copy(),
            np.full((n, k), p),
            np.zeros((n, k, k)),
            np.zeros((n, k)),
            np.zeros((n, p), bool),
        )

    @classmethod
    def warm(cls, V, s0, warm, k, dep_tol):
        """The previous working set, its constraints added one by one (rank-one updates of
        S), then lambda_W = S s0_W; kept only where lambda_W >= 0, the set still
        independent and no larger than k; cold elsewhere."""
        n, _, p = V.shape
        state = cls.cold(V, s0, k)
        count = warm.sum(axis=-1)
        ok = count <= k
        order = np.argsort(~warm, axis=-1, kind="stable")[:, :k]  # warm indices first
        rows = np.arange(n)
        for j in range(min(int(count.max(initial=0)), k)):
            has = ok & (count > j)
            q = np.where(has, order[:, j], p)
            r, z, sigma, vq2 = state.direction(np.where(has, q, 0))
            good = sigma > dep_tol * vq2
            ok &= good | ~has
            add = has & good
            w = r
            w[rows, j] = -1.0
            c = np.where(add, 1.0 / np.where(add, sigma, 1.0), 0.0)
            state.S += (c[:, None] * w)[:, :, None] * w[:, None, :]
            state.slot[add, j] = q[add]
        state.lam = _mv(state.S, state.gather(s0))
        ok &= np.all(state.lam >= 0.0, axis=-1)
        state.S[~ok] = 0.0
        state.lam[~ok] = 0.0
        state.slot[~ok] = p
        state.active = warm & ok[:, None]
        state.s = s0 - state.slope_times(state.lam)
        return state

    @property
    def used(self):
        return self.slot < self.V.shape[-1]

    def gather(self, x):
        """x (n, p) at the slots (n, k); zero in empty ones."""
        p = self.V.shape[-1]
        return np.take_along_axis(x, np.minimum(self.slot, p - 1), axis=-1) * self.used

    def slot_columns(self):
        """V_W^T (n, k, m): the working set's columns, zero in empty slots."""
        p = self.V.shape[-1]
        rows = np.arange(len(self.slot))[:, None]
        return self.V[rows, :, np.minimum(self.slot, p - 1)] * self.used[:, :, None]

    def slope_times(self, lam_slots):
        """V^T V_W lam (n, p): how the slacks fall with slot multipliers lam."""
        return np.einsum(
            "nmp,nm->np", self.V, np.einsum("nkm,nk->nm", self.slot_columns(), lam_slots)
        )

    def direction(self, q):
        """For constraint q (n,): r (n, k) = S V_W^T v_q, z = v_q - V_W r, sigma = |z|^2,
        and |v_q|^2 (the scale for the dependence test)."""
        vq = self.V[np.arange(len(q)), :, q]
        VWT = self.slot_columns()
        r = _mv(self.S, _mv(VWT, vq))
        z = vq - np.einsum("nkm,nk->nm", VWT, r)
        return r, z, np.einsum("nm,nm->n", z, z), np.einsum("nm,nm->n", vq, vq)

    def take(self, idx):
        return _State(
            self.V[idx], self.s[idx], self.slot[idx], self.S[idx], self.lam[idx], self.active[idx]
        )

    def set(self, idx, other):
        self.s[idx], self.slot[idx], self.S[idx], self.lam[idx], self.active[idx] = (
            other.s,
            other.slot,
            other.S,
            other.lam,
            other.active,
        )

    def outputs(self):
        """Multipliers (n, p), scattered from the slots, and the working set (n, p)."""
        n, _, p = self.V.shape
        lam = np.zeros((n, p + 1))
        np.put_along_axis(lam, self.slot, self.lam, axis=-1)
        return np.maximum(lam[:, :p], 0.0), self.active.copy()


def _dual_loop(
    state, s0, scale, vq2, idx, lam_out, active_out, status, feas_tol, max_iter, dep_tol
) -> int:
    """Goldfarb-Idnani iterations on the points `idx`; writes their results into the
    outputs and `status`. Finished points stay in the arrays with zero steps (cheaper than
    removing them every pass) until half have finished, then the rest are compacted."""
    p = s0.shape[-1]
    n = idx.size
    q = np.full(n, -1)  # the constraint being added; -1: pick the most violated next
    lq = np.zeros(n)  # its multiplier, grown by partial steps before it joins
    finished = np.zeros(n, bool)
    infeasible_any = np.zeros(n, bool)
    rows = np.arange(n)
    it = 0

    def flush(sel):
        """Refine and write out the points `sel` of the current arrays."""
        f = state.take(sel)
        # One refinement of the multipliers on the final working set: the rank-one
        # updates of S leave KKT residuals ~1e-11; this takes them to ~1e-13.
        res = f.gather(s0[sel] - f.slope_times(f.lam))
        f.lam = f.lam + _mv(f.S, res)
        lam_out[idx[sel]], active_out[idx[sel]] = f.outputs()

    while it < max_iter:
        it += 1
        pick = (q < 0) & ~finished
        viol = np.where(state.active, -np.inf, state.s * scale)
        best = np.argmax(viol, axis=-1)
        feasible = pick & (viol[rows, best] <= feas_tol)
        q = np.where(pick, best, q)

        r, z, sigma, _ = state.direction(np.maximum(q, 0))
        free = np.argmax(state.slot, axis=-1)  # an empty slot (index p), if any
        independent = (sigma > dep_tol * vq2[rows, q]) & (state.slot[rows, free] == p)
        # Full step: q's slack reaches zero. Partial step: an active multiplier does.
        t_full = np.where(independent, state.s[rows, q] / np.where(independent, sigma, 1.0), np.inf)
        shrinking = (state.slot < p) & (r > 0.0)  # empty slots' r is only round-off
        ratio = np.where(shrinking, state.lam / np.where(shrinking, r, 1.0), np.inf)
        j = np.argmin(ratio, axis=-1)
        t_part = ratio[rows, j]
        infeasible = ~feasible & ~finished & (t_full == np.inf) & (t_part == np.inf)
        infeasible_any |= infeasible
        finished |= feasible | infeasible
        full = (t_full <= t_part) & ~finished
        drop = (t_full > t_part) & ~finished
        t = np.where(finished, 0.0, np.minimum(t_full, t_part))

        state.lam = state.lam - t[:, None] * r
        lq = lq + t
        state.s = state.s - t[:, None] * np.einsum("nmp,nm->np", state.V, z)
        # One rank-one update of S per point. Full step, q joins slot `free`:
        # S += w w^T / sigma with w = r - e_free (the block inverse). Partial step, slot j
        # leaves: S -= S_j S_j^T / S_jj (the inverse of the smaller block).
        r[rows, free] = -1.0
        Sj = state.S[rows, :, j]
        w = np.where(full[:, None], r, Sj)
        c = np.where(
            full,
            1.0 / np.where(full, sigma, 1.0),
            np.where(drop, -1.0 / np.where(drop, Sj[rows, j], 1.0), 0.0),
        )
        state.S = state.S + (c[:, None] * w)[:, :, None] * w[:, None, :]
        rf, rd = rows[full], rows[drop]
        state.active[rf, q[full]] = True
        state.active[rd, state.slot[rd, j[drop]]] = False
        state.slot[rf, free[full]] = q[full]
        state.lam[rf, free[full]] = lq[full]
        state.slot[rd, j[drop]] = p
        state.lam[rd, j[drop]] = 0.0
        state.lam = np.maximum(state.lam, 0.0)  # round-off only: they stay >= 0 by construction
        lq = np.where(full, 0.0, lq)
        q = np.where(full, -1, q)

        n_done = np.count_nonzero(finished)
        if n_done == finished.size or 2 * n_done > finished.size:
            done = np.flatnonzero(finished)
            flush(done)
            status[idx[done]] = np.where(infeasible_any[done], Status.INFEASIBLE, Status.SOLVED)
            if n_done == finished.size:
                return it
            keep = np.flatnonzero(~finished)
            state, idx, s0 = state.take(keep), idx[keep], s0[keep]
            scale, vq2 = scale[keep], vq2[keep]
            q, lq, finished, infeasible_any = (
                q[keep],
                lq[keep],
                finished[keep],
                infeasible_any[keep],
            )
            rows = np.arange(keep.size)
    # Out of iterations: finished points as usual; the rest report the last dual iterate.
    done = np.flatnonzero(finished)
    flush(done)
    status[idx[done]] = np.where(infeasible_any[done], Status.INFEASIBLE, Status.SOLVED)
    rest = np.flatnonzero(~finished)
    lam_out[idx[rest]], active_out[idx[rest]] = state.take(rest).outputs()
    return it


def _mv(A, x):
    """Batched matrix-vector product (..., i, j) x (..., j) -> (..., i)."""
    return np.einsum("...ij,...j->...i", A, x)


def _inverse_cholesky(H):
    """W = L^-1 (B, m, m) for H = L L^T: row-by-row forward substitution, vectorised over
    the batch (m is tiny, so the loop over rows is short)."""
    L = np.linalg.cholesky(H)
    m = H.shape[-1]
    W = np.zeros_like(L)
    d = 1.0 / np.diagonal(L, axis1=-2, axis2=-1)  # (B, m)
    W[..., 0, 0] = d[..., 0]
    for i in range(1, m):
        # Row i of L W = I: L_ii W_i,:i + L_i,:i W_:i,:i = 0.
        W[..., i, :i] = -_mv(np.swapaxes(W[..., :i, :i], -1, -2), L[..., i, :i]) * d[..., i, None]
        W[..., i, i] = d[..., i]
    return W
