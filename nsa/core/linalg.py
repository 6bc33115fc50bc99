"""The per-point linear algebra that the control laws, the plants and the runner share,
written once per point and compiled: below all of them, it imports only nsa.core.compiled.

The matrix functions here are `kernel`s (nsa.core.compiled): the body is the maths for one
point, and the one definition serves one point, a batch (`.batch`) and other compiled
code; the scalar and vector helpers (`wrap_angle`, `inner`, `matvec`) are compiled
functions the kernels call. They write their results into arrays they are given and keep
their temporaries on the stack (`scratch`): nothing per point touches the heap. J (n, m)
is a Jacobian-like map of full column rank m < n. Where a J is rank-deficient to rounding,
whatever is built from its pseudoinverse is NaN: that point's command is then not finite,
and the rollout marks it failed while the batch goes on.
"""

from __future__ import annotations

import numpy as np

from nsa.core.compiled import jit, kernel, scratch

EPS = float(np.finfo(float).eps)  # a constant to the compiled code


def bmv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product: A (B, p, q) times x (B, q) -> (B, p)."""
    return np.einsum("bij,bj->bi", A, x)


def bdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched inner product: a (B, n), b (B, n) -> (B,)."""
    return np.einsum("bi,bi->b", a, b)


@jit
def wrap_angle(a):
    """An angle wrapped to [-pi, pi) (in compiled code; called from numpy, every entry of
    an array): the error maps' and the polar laws' one wrap."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@jit
def inner(a, b):
    """a . b for two vectors: a loop, where np.dot would call BLAS on a few entries."""
    s = 0.0
    for i in range(len(a)):
        s += a[i] * b[i]
    return s


@jit
def matvec(A, x, out):
    """out (p,) = A x for one matrix A (p, q) and vector x (q,), as loops."""
    for i in range(A.shape[0]):
        out[i] = inner(A[i], x)


@jit
def tmatvec(A, x, out):
    """out (q,) = A^T x for one matrix A (p, q) and vector x (p,), as loops."""
    out[:] = 0.0
    for r in range(A.shape[0]):
        for c in range(A.shape[1]):
            out[c] += A[r, c] * x[r]


@jit
def _gram_factor(J, L):
    """L (m, m) <- lower triangular with L L^T = J^T J; whether J has full column rank to
    rounding: every pivot above m eps times the Gram matrix's largest diagonal entry (its
    smallest eigenvalue against its largest, as numpy's rank test reads a matrix)."""
    n, m = J.shape
    L[:] = 0.0
    tiny = 0.0
    for i in range(m):
        for j in range(i + 1):
            for r in range(n):
                L[i, j] += J[r, i] * J[r, j]
        tiny = max(tiny, m * EPS * L[i, i])
    for j in range(m):
        for k in range(j):
            L[j, j] -= L[j, k] * L[j, k]
        if not L[j, j] > tiny:  # NaN too
            return False
        L[j, j] = np.sqrt(L[j, j])
        for i in range(j + 1, m):
            for k in range(j):
                L[i, j] -= L[i, k] * L[j, k]
            L[i, j] /= L[j, j]
    return True


@jit
def _forward(L, x):
    """x <- L^-1 x, in place, for the lower-triangular L of `_gram_factor`."""
    for i in range(len(x)):
        for k in range(i):
            x[i] -= L[i, k] * x[k]
        x[i] /= L[i, i]


@jit
def _backward(L, x):
    """x <- L^-T x, in place."""
    for i in range(len(x) - 1, -1, -1):
        for k in range(i + 1, len(x)):
            x[i] -= L[k, i] * x[k]
        x[i] /= L[i, i]


@jit
def _gram_solve(L, x):
    """x <- (L L^T)^-1 x for the factor L of `_gram_factor`: two triangular solves, in
    place (an allocation costs more than a small solve)."""
    _forward(L, x)
    _backward(L, x)


@kernel("void(f8[:, :], f8[:], f8[:])", "(n,m),(n)->(m)")
def pinv_mv(J, x, u):
    """u = J+ x (m,), the least-squares input of J u = x: (J^T J)^-1 J^T x by Cholesky,
    without forming J+; NaN where J is rank-deficient."""
    n, m = J.shape
    L = scratch((m, m))
    full_rank = _gram_factor(J, L)
    for i in range(m):  # J^T x
        u[i] = 0.0
        for r in range(n):
            u[i] += J[r, i] * x[r]
    if full_rank:
        _gram_solve(L, u)
    else:
        u[:] = np.nan


@kernel("void(f8[:, :], f8[:, :])", "(n,m)->(m,n)")
def left_pinv(J, out):
    """J+ = (J^T J)^-1 J^T (m, n), the left pseudoinverse; NaN where J is rank-deficient."""
    m = J.shape[1]
    L = scratch((m, m))
    full_rank = _gram_factor(J, L)
    if not full_rank:
        out[:] = np.nan
        return
    for r in range(J.shape[0]):
        out[:, r] = J[r]
        _gram_solve(L, out[:, r])


@kernel("void(f8[:, :], f8[:, :])", "(n,m)->(n,n)")
def range_projector(J, P):
    """P = J J+ (n, n), the orthogonal projector onto range(J); NaN where J is
    rank-deficient."""
    n, m = J.shape
    L = scratch((m, m))
    full_rank = _gram_factor(J, L)
    if not full_rank:
        P[:] = np.nan
        return
    z = scratch(m)
    for r in range(n):
        z[:] = J[r]
        _gram_solve(L, z)  # column r of J+: (J^T J)^-1 j_r
        for c in range(n):
            P[c, r] = inner(J[c], z)


@kernel("void(f8[:, :], f8[:])", "(n,n)->(n)")
def largest_column(P, p):
    """The longest column of the projector P (n, n), normalised: a unit vector spanning part
    of its range, picked from P alone (no factorisation, so no arbitrary sign)."""
    n = P.shape[0]
    best, pick = -1.0, 0
    for c in range(n):
        size = 0.0
        for r in range(n):
            size += P[r, c] * P[r, c]
        if size > best:
            best, pick = size, c
    norm = np.sqrt(best)
    for r in range(n):
        p[r] = P[r, pick] / norm


@kernel("void(f8[:, :], f8[:])", "(n,m)->(n)")
def null_direction(J, t):
    """Unit t (n,) spanning the null space of J+ (the left null space of J), for J of rank
    n - 1: I - J J+ = t t^T, so t is that projector's largest column, normalised. Its sign is
    arbitrary; the laws are built so that it does not matter. NaN where J is singular."""
    n, m = J.shape
    L = scratch((m, m))
    full_rank = _gram_factor(J, L)
    if m != n - 1 or not full_rank:  # no one null direction (the laws check the shapes)
        t[:] = np.nan
        return
    # The diagonal of I - P is 1 - |L^-1 j_r|^2 (j_r row r of J), a projector's column
    # norms squared: the largest column is picked from n triangular solves, then formed as
    # e_r - J (J^T J)^-1 j_r, without forming P.
    Y = scratch((m, n))
    Y[:] = J.T
    best, pick = -np.inf, 0
    for r in range(n):
        _forward(L, Y[:, r])
        d = 1.0 - inner(Y[:, r], Y[:, r])
        if d > best:
            best, pick = d, r
    z = Y[:, pick]
    _backward(L, z)  # (J^T J)^-1 j_pick
    size = 0.0
    for r in range(n):
        t[r] = (1.0 if r == pick else 0.0) - inner(J[r], z)
        size += t[r] * t[r]
    for r in range(n):
        t[r] /= np.sqrt(size)


@jit
def _swap_rows(A, i, j):
    for c in range(A.shape[1]):
        A[i, c], A[j, c] = A[j, c], A[i, c]


@jit
def _pivot(U, j):
    """The row i >= j of U's largest |U[i, j]|, the first of equals (the first NaN, if
    any), as np.argmax picks it."""
    pivot, best = j, abs(U[j, j])
    for i in range(j, U.shape[0]):
        size = abs(U[i, j])
        if np.isnan(size):
            return i
        if size > best:
            pivot, best = i, size
    return pivot


@jit
def _det(U):
    """det U for one square U, by Gaussian elimination with partial pivoting, which
    overwrites U."""
    k = U.shape[0]
    det = 1.0
    for j in range(k):
        pivot = _pivot(U, j)
        if pivot != j:
            _swap_rows(U, j, pivot)
            det = -det
        det *= U[j, j]
        if U[j, j] == 0.0:
            return 0.0
        for i in range(j + 1, k):
            ratio = U[i, j] / U[j, j]
            for c in range(j, k):
                U[i, c] -= ratio * U[j, c]
    return det


@kernel("void(f8[:, :], f8[:], f8[:])", "(n,m),(n)->()")
def det_with(J, t, d):
    """det [J | t] for J (n, n - 1) and t (n,)."""
    n, m = J.shape
    A = scratch((n, m + 1))
    A[:, :m] = J
    A[:, m] = t
    d[0] = _det(A) if m == n - 1 else np.nan


@kernel("void(f8[:, :], f8[:, :], f8[:, :])", "(k,k),(k,p)->(k,p)")
def solve(A, Y, X):
    """X = A^-1 Y (k, p), by Gaussian elimination with partial pivoting; NaN where A is
    singular to rounding: a pivot at or below k eps times A's largest entry."""
    k = A.shape[0]
    U = scratch((k, k))
    U[:] = A
    X[:] = Y
    scale = 0.0  # A's largest |entry|, NaN if any is (as np.max)
    for i in range(k):
        for c in range(k):
            size = abs(A[i, c])
            if np.isnan(size) or size > scale:
                scale = size
    for j in range(k):
        pivot = _pivot(U, j)
        if not np.abs(U[pivot, j]) > k * EPS * scale:  # NaN too
            X[:] = np.nan
            return
        if pivot != j:
            _swap_rows(U, j, pivot)
            _swap_rows(X, j, pivot)
        for i in range(j + 1, k):
            ratio = U[i, j] / U[j, j]
            for c in range(j, k):
                U[i, c] -= ratio * U[j, c]
            for c in range(X.shape[1]):
                X[i, c] -= ratio * X[j, c]
    for j in range(k - 1, -1, -1):
        for c in range(X.shape[1]):
            for i in range(j + 1, k):
                X[j, c] -= U[j, i] * X[i, c]
            X[j, c] /= U[j, j]


def _octonion_table() -> np.ndarray:
    """The structure constants C (7, 7, 7) of the 7-D cross product, (a x b)_k = C_ijk a_i b_j.

    From the octonions' multiplication table in the Fano-plane form: e_i x e_(i+1) =
    e_(i+3), indices mod 7, for each of the 7 lines, and the table is totally antisymmetric
    (cyclic permutations keep the sign, odd ones flip it). It is then orthogonal to both
    factors and |a x b|^2 = |a|^2 |b|^2 - (a.b)^2, as the 3-D one (tests/test_control.py).
    """
    C = np.zeros((7, 7, 7))
    for i in range(7):
        a, b, c = i, (i + 1) % 7, (i + 3) % 7
        for x, y, z in ((a, b, c), (b, c, a), (c, a, b)):
            C[x, y, z], C[y, x, z] = 1.0, -1.0
    return C


def _levi_civita() -> np.ndarray:
    """The structure constants (3, 3, 3) of the 3-D cross product: the Levi-Civita symbol."""
    C = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        C[i, j, k], C[j, i, k] = 1.0, -1.0
    return C


OCTONION = _octonion_table()
LEVI_CIVITA = _levi_civita()
for _table in (OCTONION, LEVI_CIVITA):
    _table.setflags(write=False)


def cross_product_table(n: int) -> np.ndarray:
    """The structure constants (n, n, n) of the cross product in n = 3 or 7 dimensions, the
    only ones where one exists: a bilinear map orthogonal to both factors with
    |a x b| = |a| |b| sin(angle)."""
    if n == 3:
        return LEVI_CIVITA
    if n == 7:
        return OCTONION
    raise ValueError(f"a cross product exists in 3-D and 7-D only; this state is {n}-D")


@kernel("void(f8[:], f8[:], f8[:, :, :], f8[:])", "(n),(n),(n,n,n)->(n)")
def cross(a, b, table, out):
    """a x b (n,), (a x b)_k = sum_ij C_ijk a_i b_j with the structure constants `table`
    (`cross_product_table`, or a change of basis of the octonions' in 7-D)."""
    n = len(a)
    for k in range(n):
        out[k] = 0.0
        for i in range(n):
            for j in range(n):
                if table[i, j, k] != 0.0:  # 3 of 3 x 3 in 3-D, 3 of 7 x 7 in 7-D
                    out[k] += table[i, j, k] * (a[i] * b[j])
