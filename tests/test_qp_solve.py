"""The batched dual active-set QP solver against Clarabel and against the KKT conditions."""

import warnings

import numpy as np
import pytest
import qpsolvers

from nsa.control.qp_solve import Status, solve, solve_full
from nsa.systems.unicycle import Unicycle

SIZES = [(m, p) for m in (2, 3, 4, 6) for p in (1, 3, 4, 8, 16)]


def random_qps(rng, B, m, p):
    """Random SPD H and constraints with b > 0 (u = 0 strictly feasible), g large enough
    that the unconstrained optimum usually violates some: constraints active at the optimum."""
    L = rng.standard_normal((B, m, m))
    H = L @ np.swapaxes(L, 1, 2) + 0.1 * np.eye(m)
    g = 3.0 * rng.standard_normal((B, m))
    A = rng.standard_normal((B, p, m))
    b = rng.random((B, p))
    return H, g, A, b


def clarabel(H, g, A, b):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return qpsolvers.solve_qp(
            H, g, A, b, solver="clarabel", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10
        )


def kkt_residual(H, g, A, b, u, lam):
    """Largest violation (B,) of stationarity, primal and dual feasibility, complementarity."""
    A = np.broadcast_to(A, (len(g),) + np.shape(A)[-2:])
    slack = b - np.einsum("bij,bj->bi", A, u)
    stat = np.einsum("bij,bj->bi", H, u) + g + np.einsum("bji,bj->bi", A, lam)
    return np.max(
        np.concatenate(
            [np.abs(stat), np.maximum(-slack, 0), np.maximum(-lam, 0), np.abs(lam * slack)], axis=1
        ),
        axis=1,
    )


@pytest.mark.parametrize("m,p", SIZES)
def test_matches_clarabel_and_kkt(m, p):
    rng = np.random.default_rng(100 * m + p)
    H, g, A, b = random_qps(rng, 40, m, p)
    res = solve_full(H, g, A, b)
    assert np.all(res.status == Status.SOLVED)
    assert np.max(kkt_residual(H, g, A, b, res.u, res.lam)) < 1e-8
    ref = np.array([clarabel(H[i], g[i], A[i], b[i]) for i in range(len(g))])
    np.testing.assert_allclose(res.u, ref, atol=1e-6)
    if p >= 3:  # the family exercises the active set, not just the unconstrained optimum
        assert np.mean(res.active.sum(axis=1) >= 1) > 0.5
        assert np.any(res.active.sum(axis=1) >= min(m, 2))


@pytest.mark.parametrize("m,p", [(2, 4), (3, 6), (6, 8)])
def test_zero_near_zero_and_repeated_rows_are_solved_as_clarabel_solves_them(m, p):
    """Rank-deficient constraint sets: a row exactly zero (0 <= b: no constraint where
    b >= 0, infeasible where b < 0), a row of 1e-14 scale (a constraint like any other: its
    direction counts, not its size) and a row repeated. Status and solution as Clarabel's
    on the same constraints with the tiny row normalised (Clarabel's absolute feasibility
    tolerance would take 1e-14 rows for met whatever u), without a warning (0 * inf was
    NaN, and the NaN row was taken for the most violated)."""
    rng = np.random.default_rng(31 * m + p)
    B = 60
    H, g, A, b = random_qps(rng, B, m, p)
    A[:, 0] = 0.0
    b[:, 0] = np.where(np.arange(B) % 4 == 0, -0.5, np.where(np.arange(B) % 4 == 1, 0.0, 0.7))
    A[:, 1] *= 1e-14
    b[:, 1] = np.where(np.arange(B) % 3 == 0, 0.0, 1e-15)
    A[:, 2], b[:, 2] = A[:, 3], b[:, 3]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u, status = solve(H, g, A, b)
    A_ref, b_ref = A.copy(), b.copy()
    size = np.linalg.norm(A[:, 1], axis=-1)
    A_ref[:, 1] /= size[:, None]
    b_ref[:, 1] /= size
    for i in range(B):
        ref = clarabel(H[i], g[i], A_ref[i], b_ref[i])
        if b[i, 0] < 0:
            assert ref is None and status[i] == Status.INFEASIBLE, i
            continue
        assert ref is not None and status[i] == Status.SOLVED, i
        np.testing.assert_allclose(u[i], ref, atol=1e-6)


def test_unicycle_diamond_shared_A():
    """The NSA-QP family: min |J u - r|^2 + eps |u|^2 s.t. wheel-speed limits, A shared."""
    uni = Unicycle()
    G = uni._wheel_map
    hi = uni.model.actuator_ctrlrange[:, 1]
    lo = uni.model.actuator_ctrlrange[:, 0]
    rng = np.random.default_rng(7)
    B, eps = 300, 1e-3
    x = rng.uniform(-np.pi, np.pi, (B, 3))
    J = Unicycle.jacobian(x)
    r = rng.standard_normal((B, 3)) * rng.choice([0.1, 3.0, 30.0], (B, 1))
    H = 2 * (np.swapaxes(J, 1, 2) @ J + eps * np.eye(2))
    g = -2 * np.einsum("bji,bj->bi", J, r)
    A = np.vstack([G, -G])
    b = np.broadcast_to(np.concatenate([hi, -lo]), (B, 4))
    res = solve_full(H, g, A, b)
    assert np.all(res.status == Status.SOLVED)
    assert np.max(kkt_residual(H, g, A, b, res.u, res.lam)) < 1e-8
    assert 0.2 < np.mean(res.active.any(axis=1)) < 1.0  # both regimes present
    idx = rng.choice(B, 40, replace=False)
    ref = np.array([clarabel(H[i], g[i], A, b[i]) for i in idx])
    np.testing.assert_allclose(res.u[idx], ref, rtol=1e-6, atol=1e-6)


def test_infeasible_flagged_among_feasible():
    rng = np.random.default_rng(3)
    B, m = 60, 3
    H, g, A, b = random_qps(rng, B, m, 6)
    bad = rng.random(B) < 0.5
    # Half the points get c^T u <= beta and c^T u >= beta + 1; in the other half the same
    # two rows are a consistent slab that contains u = 0.
    c = rng.standard_normal((B, m))
    A = np.concatenate([A, c[:, None], -c[:, None]], axis=1)
    b = np.concatenate(
        [b, np.where(bad, -1.0, 1.0)[:, None], np.where(bad, 0.0, 1.0)[:, None]], axis=1
    )
    res = solve_full(H, g, A, b)
    np.testing.assert_array_equal(res.status == Status.INFEASIBLE, bad)
    np.testing.assert_array_equal(res.status == Status.SOLVED, ~bad)
    assert (
        np.max(kkt_residual(H[~bad], g[~bad], A[~bad], b[~bad], res.u[~bad], res.lam[~bad])) < 1e-8
    )


def test_infeasible_triangle():
    """Three half-planes a_i^T u <= -1 with sum a_i = 0: empty, though any two are not."""
    ang = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    A = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    B = 5
    u, status = solve(np.broadcast_to(np.eye(2), (B, 2, 2)), np.zeros((B, 2)), A, -np.ones((B, 3)))
    assert np.all(status == Status.INFEASIBLE)


def test_degenerate_constraints():
    """Duplicated rows and three constraints through the optimum (no LICQ) still solve."""
    rng = np.random.default_rng(5)
    B = 50
    H, g, A, b = random_qps(rng, B, 2, 3)
    A = np.concatenate([A, A[:, :1]], axis=1)  # row 0 twice
    b = np.concatenate([b, b[:, :1]], axis=1)
    # A third row through the intersection of rows 1 and 2.
    corner = np.linalg.solve(A[:, 1:3], b[:, 1:3, None])[..., 0]
    c = A[:, 1] + A[:, 2]
    A = np.concatenate([A, c[:, None]], axis=1)
    b = np.concatenate([b, np.einsum("bi,bi->b", c, corner)[:, None]], axis=1)
    res = solve_full(H, g, A, b)
    assert np.all(res.status == Status.SOLVED)
    assert np.max(kkt_residual(H, g, A, b, res.u, res.lam)) < 1e-8
    ref = np.array([clarabel(H[i], g[i], A[i], b[i]) for i in range(B)])
    np.testing.assert_allclose(res.u, ref, atol=1e-6)


def test_warm_start_same_answer_fewer_passes():
    rng = np.random.default_rng(11)
    H, g, A, b = random_qps(rng, 200, 4, 8)
    cold = solve_full(H, g, A, b)
    # The next "step": slightly moved data; warm from the previous active set.
    g2 = g + 1e-3 * rng.standard_normal(g.shape)
    warm = solve_full(H, g2, A, b, warm=cold.active)
    cold2 = solve_full(H, g2, A, b)
    assert np.all(warm.status == Status.SOLVED)
    np.testing.assert_allclose(warm.u, cold2.u, atol=1e-10)
    assert warm.iterations < cold2.iterations
    # A wrong warm set (random) must not change the answer, only the work.
    junk = solve_full(H, g2, A, b, warm=rng.random((200, 8)) < 0.3)
    assert np.all(junk.status == Status.SOLVED)
    np.testing.assert_allclose(junk.u, cold2.u, atol=1e-10)


def test_max_iterations_reported():
    rng = np.random.default_rng(13)
    H, g, A, b = random_qps(rng, 100, 6, 16)
    res = solve_full(H, g, A, b, max_iter=1)
    full = solve_full(H, g, A, b)
    needs_more = full.active.sum(axis=1) > 1
    assert needs_more.any()
    assert np.all(res.status[needs_more] == Status.MAX_ITER)
    assert np.all(full.status == Status.SOLVED)


def test_a_point_whose_H_is_not_positive_definite_is_not_solved_alone():
    """A point whose H is singular (or indefinite) to rounding reports NOT_CONVEX with u
    NaN; the batch's other points are solved as they are alone."""
    rng = np.random.default_rng(17)
    H, g, A, b = random_qps(rng, 6, 3, 4)
    H[1] = np.diag([1.0, 1.0, 0.0])
    H[4] = np.diag([1.0, -1.0, 2.0])
    res = solve_full(H, g, A, b)
    bad = np.isin(np.arange(6), [1, 4])
    assert np.all(res.status[bad] == Status.NOT_CONVEX) and np.isnan(res.u[bad]).all()
    assert np.all(res.status[~bad] == Status.SOLVED)
    for i in np.flatnonzero(~bad):
        alone = solve_full(H[i : i + 1], g[i : i + 1], A[i : i + 1], b[i : i + 1])
        np.testing.assert_array_equal(alone.u[0], res.u[i])
