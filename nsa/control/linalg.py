"""Batched linear algebra for Jacobian-like maps J (B, n, m) of full column rank m < n."""

from __future__ import annotations

from functools import reduce

import numpy as np

from nsa.control.gram import gram_solve, null_rows


def columns(a: np.ndarray) -> list[np.ndarray]:
    """The entries a[..., j] along the last axis, each of the leading shape (a scalar
    where there is none). Arithmetic on these runs over whole columns: numpy broadcasts
    a (k,) array over (B, k) through an inner loop of k elements, several times slower."""
    return [a[..., j] for j in range(a.shape[-1])]


def bmv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product: A (B, p, q) times x (B, q) -> (B, p)."""
    return np.einsum("bij,bj->bi", A, x)


def bdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched inner product: a (B, n), b (B, n) -> (B,)."""
    return np.einsum("bi,bi->b", a, b)


def left_pinv(J: np.ndarray) -> np.ndarray:
    """J+ = (J^T J)^-1 J^T, the left pseudoinverse, (B, m, n).

    Where a J of the batch is rank-deficient, its J+ is NaN: that point's command is then
    not finite, and the rollout marks it failed while the rest of the batch goes on. Two or
    three inputs, the common cases, take the inverse of J^T J written out (_gram_inverse);
    more take a compiled Cholesky solve per point (gram.gram_solve): batched solve and matmul
    on stacks of small matrices cost several times either (speed/bench_rollout.py).
    """
    n, m = J.shape[-2:]
    if m in (2, 3):
        col, adj, inv_det = _gram_inverse(J)
        out = np.empty(J.shape[:-2] + (m, n))
        for k in range(m):
            w = [adj[k][j] * inv_det for j in range(m)]  # row k of (J^T J)^-1
            for i in range(n):
                out[..., k, i] = _dot(w, [col[j][i] for j in range(m)])
        return out
    flat = _stack(J)
    out = np.empty((len(flat), m, n))
    gram_solve(flat, np.ascontiguousarray(np.swapaxes(flat, -1, -2)), out)
    return out.reshape(J.shape[:-2] + (m, n))


def pinv_mv(J: np.ndarray, x: np.ndarray) -> np.ndarray:
    """J+ x (B, m) for x (B, n): the least-squares input of J u = x, NaN where J is
    rank-deficient (as left_pinv), without forming J+: (J^T J)^-1 applied to the m inner
    products J^T x."""
    m = J.shape[-1]
    if m not in (2, 3):
        flat = _stack(J)
        out = np.empty((len(flat), m, 1))
        rhs = np.einsum("bji,bj->bi", flat, np.reshape(x, (-1, J.shape[-2])))
        gram_solve(flat, rhs[:, :, None], out)
        return out.reshape(J.shape[:-2] + (m,))
    col, adj, inv_det = _gram_inverse(J)
    v = [_dot(c, columns(x)) for c in col]  # J^T x
    return np.stack([_dot(adj[k], v) * inv_det for k in range(m)], axis=-1)


def _dot(a: list[np.ndarray], b: list[np.ndarray]) -> np.ndarray:
    """sum_i a_i b_i of two lists of (B,) entries."""
    return reduce(np.add, [p * q for p, q in zip(a, b)])


def _gram_inverse(J: np.ndarray) -> tuple[list, list, np.ndarray]:
    """J's columns as lists of their (B,) entries, and (J^T J)^-1 = adj(G) / det(G) for
    m = 2 or 3 as the adjugate (lists of (B,) entries) and 1 / det (B,), NaN where G is
    singular. Entry by entry: arithmetic on (B,) arrays costs a fraction of batched
    products of (B, n, m) stacks."""
    n, m = J.shape[-2:]
    col = [[J[..., i, j] for i in range(n)] for j in range(m)]
    G = [[None] * m for _ in range(m)]
    for i in range(m):
        for j in range(i, m):
            G[i][j] = G[j][i] = _dot(col[i], col[j])
    if m == 2:
        adj = [[G[1][1], -G[0][1]], [-G[0][1], G[0][0]]]
    else:  # the cofactors of a symmetric 3 x 3
        (a, b, c), (_, d, e), (_, _, f) = G
        adj = [
            [d * f - e * e, c * e - b * f, b * e - c * d],
            [c * e - b * f, a * f - c * c, b * c - a * e],
            [b * e - c * d, b * c - a * e, a * d - b * b],
        ]
    det = _dot(G[0], [adj[j][0] for j in range(m)])
    # Singular as np.linalg would find it, to rounding: det = the eigenvalues' product, at
    # most (smallest) (trace)^(m-1), so a smallest eigenvalue at or below m eps times the
    # largest (at most the trace) gives det <= m eps trace^m.
    trace = reduce(np.add, [G[i][i] for i in range(m)])
    singular = ~(det > m * np.finfo(float).eps * trace**m)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = np.where(singular, np.nan, 1.0 / det)
    return col, adj, inv_det


def inv3(A: np.ndarray) -> np.ndarray:
    """The inverse of each 3 x 3 A (B, 3, 3), as its adjugate over its determinant entry by
    entry (np.linalg.solve and inv on stacks of 3 x 3 cost ten times as much); NaN where
    A is singular to rounding: |det| at most 3 eps times the product of the rows' norms,
    det's bound (Hadamard's)."""
    a = [[A[..., i, j] for j in range(3)] for i in range(3)]
    # cof[i][j]: the cofactor of entry (i, j)
    cof = [
        [
            a[(i + 1) % 3][(j + 1) % 3] * a[(i + 2) % 3][(j + 2) % 3]
            - a[(i + 1) % 3][(j + 2) % 3] * a[(i + 2) % 3][(j + 1) % 3]
            for j in range(3)
        ]
        for i in range(3)
    ]
    det = _dot(a[0], cof[0])
    bound = np.prod(np.linalg.norm(A, axis=-1), axis=-1)
    singular = ~(np.abs(det) > 3 * np.finfo(float).eps * bound)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = np.where(singular, np.nan, 1.0 / det)
    out = np.empty(A.shape)
    for i in range(3):
        for j in range(3):
            out[..., i, j] = cof[j][i] * inv_det  # the adjugate is the cofactors' transpose
    return out


def _det(a: list[list[np.ndarray]]) -> np.ndarray:
    """The determinant of a k x k matrix (k <= 3) given as lists of (B,) entries."""
    k = len(a)
    if k == 1:
        return a[0][0]
    if k == 2:
        return a[0][0] * a[1][1] - a[0][1] * a[1][0]
    return (
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    )


# Up to this many states the cofactors are written out (minors of at most 3 x 3).
COFACTOR_STATES = 4


def cofactor_vector(J: np.ndarray) -> np.ndarray:
    """c (B, n) with det [J | t] = t . c for every t: the cofactors of the last column of
    [J | t], c_i = (-1)^(i + n - 1) det(J without row i), for J (B, n, n - 1). It is
    orthogonal to J's columns (the generalised cross product of them; in 3-D c = g1 x g2),
    so it spans the null space of J+, and |c| = sqrt(det J^T J) is zero only where J is
    rank-deficient."""
    n = J.shape[-2]
    if J.shape[-1] != n - 1:
        raise ValueError(f"J+ must have a one-dimensional null space; J is {n}x{J.shape[-1]}")
    rows = list(range(n))
    if n <= COFACTOR_STATES:
        a = [[J[..., i, j] for j in range(n - 1)] for i in range(n)]
        minors = [_det([a[r] for r in rows if r != i]) for i in rows]
    else:
        minors = [np.linalg.det(J[..., [r for r in rows if r != i], :]) for i in rows]
    return np.stack([m if (i + n - 1) % 2 == 0 else -m for i, m in enumerate(minors)], axis=-1)


def det_with(J: np.ndarray, t: np.ndarray) -> np.ndarray:
    """det [J | t] (B,), J (B, n, n - 1) and t (B, n), by the cofactors of t's column."""
    if J.shape[-2] <= COFACTOR_STATES:
        return bdot(t, cofactor_vector(J))
    return np.linalg.det(np.concatenate([J, t[..., None]], axis=-1))


def null_direction(J: np.ndarray) -> np.ndarray:
    """Unit t (B, n) spanning the null space of J+ (= the left null space of J).

    Up to COFACTOR_STATES states it is the cofactor vector, normalised (the cross product
    of J's columns in 3-D): a few products per entry. Beyond, J has rank n - 1, so
    I - J J+ = t t^T, and t is that projector's largest column, normalised: the last
    left-singular vector of J up to sign, without an SVD per step, and without forming
    J+ (gram.null_rows). The sign is arbitrary here; the controllers are built so that it does
    not matter. NaN where J is singular.
    """
    n = J.shape[-2]
    if J.shape[-1] != n - 1:
        raise ValueError(f"J+ must have a one-dimensional null space; J is {n}x{J.shape[-1]}")
    if n <= COFACTOR_STATES:
        c = cofactor_vector(J)
        with np.errstate(divide="ignore", invalid="ignore"):  # NaN for a singular J
            return c / np.linalg.norm(c, axis=-1)[..., None]
    flat = _stack(J)
    out = np.empty(flat.shape[:-1])
    null_rows(flat, out)
    return out.reshape(J.shape[:-1])


def _stack(J: np.ndarray) -> np.ndarray:
    """J as one contiguous float stack (B, n, m), whatever its leading axes, for the
    compiled solves."""
    return np.ascontiguousarray(np.reshape(J, (-1, *J.shape[-2:])), dtype=float)


def largest_column(P: np.ndarray) -> np.ndarray:
    """The longest column of each projector P (B, n, n), normalised: a unit vector spanning
    part of its range, picked from P alone (no SVD factor, so no arbitrary sign)."""
    col = np.argmax(np.einsum("bij,bij->bj", P, P), axis=-1)
    p = np.take_along_axis(P, col[:, None, None], axis=-1)[..., 0]
    return p / np.linalg.norm(p, axis=-1)[..., None]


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


OCTONION = _octonion_table()


def cross(a: np.ndarray, b: np.ndarray, table: np.ndarray | None = None) -> np.ndarray:
    """a x b (B, n) for n = 3 or 7, the only dimensions where a cross product exists: a
    bilinear map orthogonal to both factors with |a x b| = |a| |b| sin(angle). `table`:
    the 7-D product's structure constants (7, 7, 7), default the octonions'."""
    n = a.shape[-1]
    if n == 3:
        a, b = a.T, b.T  # written out: np.cross costs three times as much on small batches
        return np.stack(
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
            axis=-1,
        )
    if n == 7:
        return _cross_terms(a, b, OCTONION if table is None else table)
    raise ValueError(f"a cross product exists in 3-D and 7-D only; this state is {n}-D")


def _cross_terms(a: np.ndarray, b: np.ndarray, table: np.ndarray) -> np.ndarray:
    """(a x b)_k = sum_(i < j) C_ijk (a_i b_j - a_j b_i), the table being antisymmetric in
    (i, j): three terms per component in 7-D, written out (an einsum over the whole
    7 x 7 x 7 table costs fifteen times as much)."""
    n = a.shape[-1]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    for k in range(n):
        terms = [
            table[i, j, k] * (a[..., i] * b[..., j] - a[..., j] * b[..., i])
            for i in range(n)
            for j in range(i + 1, n)
            if table[i, j, k] != 0
        ]
        out[..., k] = reduce(np.add, terms)
    return out
