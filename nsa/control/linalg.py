"""Batched linear algebra for Jacobian-like maps J (B, n, m) of full column rank m < n."""

from __future__ import annotations

import numpy as np


def bmv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Batched matrix-vector product: A (B, p, q) times x (B, q) -> (B, p)."""
    return np.einsum("bij,bj->bi", A, x)


def bdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Batched inner product: a (B, n), b (B, n) -> (B,)."""
    return np.einsum("bi,bi->b", a, b)


def left_pinv(J: np.ndarray) -> np.ndarray:
    """J+ = (J^T J)^-1 J^T, the left pseudoinverse, (B, m, n).

    Where a J of the batch is rank-deficient, its J+ is NaN: that point's command is then
    not finite, and the rollout marks it failed while the rest of the batch goes on
    (np.linalg.solve alone would raise for the whole batch). Two or three inputs, the
    common cases, take the inverse of J^T J written out (its adjugate over its
    determinant): batched solve and matmul on stacks of tiny matrices cost several times
    as much (speed/bench_rollout.py).
    """
    if J.shape[-1] in (2, 3):
        return _left_pinv_adjugate(J)
    JT = np.swapaxes(J, -1, -2)
    G = JT @ J
    try:
        return np.linalg.solve(G, JT)
    except np.linalg.LinAlgError:  # rare: only when some G is exactly singular
        s = np.linalg.svd(G, compute_uv=False)
        singular = ~(s[..., -1] > s[..., 0] * np.finfo(float).eps * G.shape[-1])
        G = np.where(singular[..., None, None], np.eye(G.shape[-1]), G)
        out = np.linalg.solve(G, JT)
        out[singular] = np.nan
        return out


def _left_pinv_adjugate(J: np.ndarray) -> np.ndarray:
    """left_pinv for m = 2 or 3: (J^T J)^-1 = adj(G) / det(G), G = J^T J from the columns'
    inner products, then row i of J+ is sum_j (G^-1)_ij g_j."""
    m = J.shape[-1]
    g = [J[..., i] for i in range(m)]  # the columns, (B, n)
    G = [[bdot(g[i], g[j]) for j in range(m)] for i in range(m)]
    if m == 2:
        adj = [[G[1][1], -G[0][1]], [-G[0][1], G[0][0]]]
    else:  # the cofactors of a symmetric 3 x 3
        (a, b, c), (_, d, e), (_, _, f) = G
        adj = [
            [d * f - e * e, c * e - b * f, b * e - c * d],
            [c * e - b * f, a * f - c * c, b * c - a * e],
            [b * e - c * d, b * c - a * e, a * d - b * b],
        ]
    det = sum(G[0][j] * adj[j][0] for j in range(m))
    # Singular as np.linalg would find it, to rounding: det = the eigenvalues' product, at
    # most (smallest) (trace)^(m-1), so a smallest eigenvalue at or below m eps times the
    # largest (at most the trace) gives det <= m eps trace^m.
    trace = sum(G[i][i] for i in range(m))
    singular = ~(det > m * np.finfo(float).eps * trace**m)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_det = np.where(singular, np.nan, 1.0 / det)[:, None]
    return np.stack(
        [sum(adj[i][j][:, None] * g[j] for j in range(m)) * inv_det for i in range(m)], axis=1
    )


def null_direction(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """Unit t (B, n) spanning the null space of J+ (= the left null space of J).

    J has rank n - 1, so I - J J+ = t t^T. t is that projector's largest column,
    normalised: the last left-singular vector of J up to sign, without an SVD per step.
    In 3-D it is the cross product of J's two columns, normalised, which costs less.
    The sign is arbitrary here; the controllers are built so that it does not matter.
    """
    n = J.shape[-2]
    if J.shape[-1] != n - 1:
        raise ValueError(f"J+ must have a one-dimensional null space; J is {n}x{J.shape[-1]}")
    if n == 3:
        with np.errstate(divide="ignore", invalid="ignore"):  # NaN for a singular J
            t = cross(J[..., 0], J[..., 1])
            return t / np.linalg.norm(t, axis=-1, keepdims=True)
    return largest_column(np.eye(n) - J @ J_pinv)


def largest_column(P: np.ndarray) -> np.ndarray:
    """The longest column of each projector P (B, n, n), normalised: a unit vector spanning
    part of its range, picked from P alone (no SVD factor, so no arbitrary sign)."""
    col = np.argmax(np.einsum("bij,bij->bj", P, P), axis=-1)
    p = np.take_along_axis(P, col[:, None, None], axis=-1)[..., 0]
    return p / np.linalg.norm(p, axis=-1, keepdims=True)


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


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b (B, n) for n = 3 or 7, the only dimensions where a cross product exists: a
    bilinear map orthogonal to both factors with |a x b| = |a| |b| sin(angle)."""
    n = a.shape[-1]
    if n == 3:
        a, b = a.T, b.T  # written out: np.cross costs three times as much on small batches
        return np.stack(
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
            axis=-1,
        )
    if n == 7:
        return np.einsum("bi,bj,ijk->bk", a, b, OCTONION)
    raise ValueError(f"a cross product exists in 3-D and 7-D only; this state is {n}-D")
