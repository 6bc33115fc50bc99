"""Least squares through J's Gram matrix G = J^T J for many inputs (m >= 4), compiled.

Beyond three inputs the inverse of G is no longer worth writing out (linalg._gram_inverse),
and numpy's batched solve on stacks of small matrices costs some microseconds a point. Here
each point's G is factored as L L^T (Cholesky: G is positive definite where J has full
column rank) by numba, a block of BLOCK points at a time, components first: every inner
loop runs over the block's points, so the factorisation's chain of square roots and
divisions runs for many points side by side instead of one after another.
"""

from __future__ import annotations

import numba
import numpy as np

BLOCK = 64  # points per pass: the block's arrays stay in the first-level cache
EPS = float(np.finfo(float).eps)  # a constant to the compiled code


@numba.njit(cache=True)
def _load(J, start, nb, A) -> None:
    """A (n, m, BLOCK) <- J[start : start + nb] (B, n, m), the points last."""
    for r in range(J.shape[1]):
        for i in range(J.shape[2]):
            for b in range(nb):
                A[r, i, b] = J[start + b, r, i]


@numba.njit(cache=True)
def _cholesky(A, nb, L, ok) -> None:
    """L (m, m, BLOCK) lower triangular with L L^T = G = A^T A for each of the nb points of
    the block A (n, m, BLOCK); ok[b] False where G is singular to rounding: a pivot at or
    below m eps times G's largest diagonal entry (as linalg._gram_inverse, the smallest
    eigenvalue against the largest). A failed pivot is taken as 1 so the rest stays finite;
    the caller writes NaN for that point."""
    n, m = A.shape[0], A.shape[1]
    for i in range(m):
        for j in range(i + 1):
            for b in range(nb):
                L[i, j, b] = 0.0
    for r in range(n):
        for i in range(m):
            for j in range(i + 1):
                for b in range(nb):
                    L[i, j, b] += A[r, i, b] * A[r, j, b]
    tiny = np.zeros(nb)
    for b in range(nb):
        ok[b] = True
        for i in range(m):
            tiny[b] = max(tiny[b], m * EPS * L[i, i, b])
    for j in range(m):
        for k in range(j):
            for b in range(nb):
                L[j, j, b] -= L[j, k, b] * L[j, k, b]
        for b in range(nb):
            if not L[j, j, b] > tiny[b]:  # NaN too
                ok[b] = False
                L[j, j, b] = 1.0
            L[j, j, b] = np.sqrt(L[j, j, b])
        for i in range(j + 1, m):
            for k in range(j):
                for b in range(nb):
                    L[i, j, b] -= L[i, k, b] * L[j, k, b]
            for b in range(nb):
                L[i, j, b] /= L[j, j, b]


@numba.njit(cache=True)
def _forward(L, X, nb) -> None:
    """X (m, k, BLOCK) <- L^-1 X, for each point of the block."""
    m, k = X.shape[0], X.shape[1]
    for i in range(m):
        for c in range(k):
            for j in range(i):
                for b in range(nb):
                    X[i, c, b] -= L[i, j, b] * X[j, c, b]
            for b in range(nb):
                X[i, c, b] /= L[i, i, b]


@numba.njit(cache=True)
def _backward(L, X, nb) -> None:
    """X (m, k, BLOCK) <- L^-T X, for each point of the block."""
    m, k = X.shape[0], X.shape[1]
    for i in range(m - 1, -1, -1):
        for c in range(k):
            for j in range(i + 1, m):
                for b in range(nb):
                    X[i, c, b] -= L[j, i, b] * X[j, c, b]
            for b in range(nb):
                X[i, c, b] /= L[i, i, b]


@numba.njit(cache=True)
def gram_solve(J, R, out) -> None:
    """out[p] = (J[p]^T J[p])^-1 R[p] for J (B, n, m) and R, out (B, m, k); NaN where the
    Gram matrix is singular."""
    B, n, m = J.shape
    k = R.shape[2]
    A, L = np.empty((n, m, BLOCK)), np.empty((m, m, BLOCK))
    X, ok = np.empty((m, k, BLOCK)), np.empty(BLOCK, dtype=np.bool_)
    for start in range(0, B, BLOCK):
        nb = min(BLOCK, B - start)
        _load(J, start, nb, A)
        _load(R, start, nb, X)
        _cholesky(A, nb, L, ok)
        _forward(L, X, nb)
        _backward(L, X, nb)
        for b in range(nb):
            for i in range(m):
                for c in range(k):
                    out[start + b, i, c] = X[i, c, b] if ok[b] else np.nan


@numba.njit(cache=True)
def null_rows(J, out) -> None:
    """out[p] (n,): the largest column of I - J G^-1 J^T (G = J^T J) for J[p] (n, n - 1),
    normalised, or NaN where G is singular. Its k-th diagonal entry, 1 - |L^-1 j_k|^2 (j_k
    row k of J), is also the column's squared norm (a projector's), so the column is picked
    from n triangular solves; the column itself is e_k - J G^-1 j_k."""
    B, n, m = J.shape
    A, L = np.empty((n, m, BLOCK)), np.empty((m, m, BLOCK))
    Y, ok = np.empty((m, n, BLOCK)), np.empty(BLOCK, dtype=np.bool_)
    z = np.empty((m, 1, BLOCK))  # G^-1 j_pick, per point
    pick = np.zeros(BLOCK, dtype=np.int64)
    for start in range(0, B, BLOCK):
        nb = min(BLOCK, B - start)
        _load(J, start, nb, A)
        _cholesky(A, nb, L, ok)
        for i in range(m):  # Y = J^T, then L^-1 J^T: column r is L^-1 j_r
            for r in range(n):
                for b in range(nb):
                    Y[i, r, b] = A[r, i, b]
        _forward(L, Y, nb)
        for b in range(nb):
            best = -np.inf
            for r in range(n):
                d = 1.0
                for i in range(m):
                    d -= Y[i, r, b] * Y[i, r, b]
                if d > best:
                    best, pick[b] = d, r
            for i in range(m):
                z[i, 0, b] = Y[i, pick[b], b]
        _backward(L, z, nb)  # L^-T (L^-1 j_pick) = G^-1 j_pick
        for b in range(nb):
            if not ok[b]:
                out[start + b] = np.nan
                continue
            norm = 0.0
            for r in range(n):
                v = 1.0 if r == pick[b] else 0.0
                for j in range(m):
                    v -= A[r, j, b] * z[j, 0, b]
                out[start + b, r] = v
                norm += v * v
            norm = np.sqrt(norm)
            for r in range(n):
                out[start + b, r] /= norm
