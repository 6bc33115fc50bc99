"""Properties of IKC and NSA on random Jacobians and on the kinematic unicycle."""

import os
import subprocess
import sys

import numpy as np
import pytest

from nsa.benchmark import default_benchmark
from nsa.control import IKC, NSA, Controller, InputLimits, controller_class, controller_names
from nsa.control.nsa import (
    MAX_SWITCH_ANGLE,
    avoidance_term,
    cross_table,
    paired_projector,
    range_slide,
    skew_direction,
    skew_input_form,
)
from nsa.core.linalg import (
    OCTONION,
    bdot,
    bmv,
    cross_product_table,
    det_with,
    left_pinv,
    null_direction,
    pinv_mv,
    solve,
)
from nsa.core.linalg import cross as cross_with
from nsa.run.kinematic import converged, simulate
from nsa.systems import Unicycle, get_system

RNG = np.random.default_rng(7)
B = 2000
UNICYCLE = Unicycle()
BENCH = default_benchmark(get_system("unicycle"))
TARGET = BENCH.target_state(UNICYCLE)
TOL = BENCH.tolerances(UNICYCLE)


def cross(a, b, table=None):
    """a x b with the cross product's own table (default: the one of their dimension)."""
    return cross_with.batch(a, b, cross_product_table(a.shape[-1]) if table is None else table)


def cross_term(lam, t, J, orient_band, switch_angle):
    """NSA's avoidance term in its cross-product form, t oriented towards lambda."""
    n, m = J.shape[-2:]
    zeros = np.zeros((m, m))
    return avoidance_term.batch(
        lam, t, J, orient_band, switch_angle, 1.0, zeros, cross_product_table(n), False
    )


def unicycle_J(heading):
    return UNICYCLE.jacobian(np.stack([0 * heading, 0 * heading, heading], axis=1))


def converged_from(command, x0, horizon=30.0):
    """The fraction of x0 from which the kinematic unicycle converges under `command`."""
    return converged(UNICYCLE, TARGET, simulate(UNICYCLE, command, x0, TARGET, horizon), TOL).mean()


# The floating arm's relabelled 7-D cross product (benchmarks/floating_arm/default.toml)
SLOTS = (0, 1, 3, 6, 2, 5, 4)
CASES = [(3, "cross"), (7, "cross"), (3, "skew"), (4, "skew"), (5, "skew"), (7, "skew")]
CASES += [(7, "slots")]


@pytest.fixture(params=CASES, ids=[f"{n}-D-{form}" for n, form in CASES])
def random_case(request):
    """Random J (B, n, n - 1) and errors: the cross product where it exists (in the
    state's order and relabelled by cross_slots), the skew-symmetric form in every
    dimension (odd m = n - 1 too: n = 4)."""
    n, form = request.param
    J = RNG.normal(size=(B, n, n - 1))
    e = RNG.normal(size=(B, n)) * RNG.uniform(0.01, 3.0, size=(B, 1))
    K = tuple(RNG.uniform(0.5, 2.0, size=n))
    if form == "slots":
        return J, e, NSA(K=K, kK=0.7, kN=3.0, form="cross", cross_slots=SLOTS)
    return J, e, NSA(K=K, kK=0.7, kN=3.0, form=form)


def term_of(nsa, lam, J, t=None):
    """NSA's avoidance term for lambda and J, in nsa's own form."""
    t = null_direction.batch(J) if t is None else t
    omega, table, skew = nsa.forms(*J.shape[-2:])
    return avoidance_term.batch(
        lam, t, J, nsa.orient_band, nsa.switch_angle, 1.0, omega, table, skew
    )


def test_null_direction_is_last_left_singular_vector(random_case):
    J, _, _ = random_case
    t = null_direction.batch(J)
    U = np.linalg.svd(J)[0]
    np.testing.assert_allclose(np.abs(np.einsum("bi,bi->b", t, U[:, :, -1])), 1.0, atol=1e-9)


@pytest.mark.parametrize("n", [3, 4, 5, 7])
def test_null_direction_along_an_axis_is_that_axis(n):
    """Where t is a coordinate axis (J's row k is zero), every other column of I - J J+ is
    zero: t must come from the largest column, not any."""
    J = RNG.normal(size=(B, n, n - 1))
    k = RNG.integers(n, size=B)
    J[np.arange(B), k] = 0.0
    t = null_direction.batch(J)
    np.testing.assert_allclose(np.abs(t), np.eye(n)[k], atol=1e-12)


@pytest.mark.parametrize("n", range(2, 8))
def test_det_with_is_the_determinant(n):
    """det [J | t], J (n, n - 1) and t (n,), is numpy's determinant of the stacked matrix."""
    J, t = RNG.normal(size=(B, n, n - 1)), RNG.normal(size=(B, n))
    det = np.linalg.det(np.concatenate([J, t[:, :, None]], axis=2))
    np.testing.assert_allclose(det_with.batch(J, t), det, rtol=1e-9, atol=1e-9)


def test_solve_is_the_inverse_and_nan_where_singular():
    A = RNG.normal(size=(B, 3, 3)) * np.exp(RNG.normal(size=(B, 1, 1)))
    A[3] = np.outer([1.0, 2.0, 3.0], [0.5, -1.0, 2.0])  # rank one
    A[5, 2] = A[5, 0] - 2 * A[5, 1]  # rank two
    out = solve.batch(A, np.broadcast_to(np.eye(3), A.shape))
    singular = np.zeros(B, dtype=bool)
    singular[[3, 5]] = True
    assert np.isnan(out[singular]).all() and np.isfinite(out[~singular]).all()
    np.testing.assert_allclose(out[~singular], np.linalg.inv(A[~singular]), rtol=1e-7, atol=1e-9)


def test_left_pinv_is_the_pseudoinverse(random_case):
    """Not any left inverse: the Moore-Penrose one, (J^T J)^-1 J^T."""
    J, _, _ = random_case
    np.testing.assert_allclose(left_pinv.batch(J), np.linalg.pinv(J), atol=1e-9)
    for n, m in ((5, 2), (4, 3), (6, 3)):  # other shapes
        J = RNG.normal(size=(B, n, m))
        np.testing.assert_allclose(left_pinv.batch(J), np.linalg.pinv(J), atol=1e-8)


@pytest.mark.parametrize("lead", [(), (2, 3)])
@pytest.mark.parametrize("n, m", [(3, 2), (7, 6)])
def test_pseudoinverse_and_null_line_take_any_leading_axes(lead, n, m):
    """One J (n, m) or a stack of any shape."""
    J, x = RNG.normal(size=(*lead, n, m)), RNG.normal(size=(*lead, n))
    np.testing.assert_allclose(left_pinv.batch(J), np.linalg.pinv(J), atol=1e-9)
    np.testing.assert_allclose(
        pinv_mv.batch(J, x), np.einsum("...ij,...j->...i", np.linalg.pinv(J), x), atol=1e-9
    )
    t = null_direction.batch(J)
    assert t.shape == (*lead, n)
    np.testing.assert_allclose(np.einsum("...ij,...i->...j", J, t), 0.0, atol=1e-9)


def test_pinv_mv_applies_the_pseudoinverse(random_case):
    """J+ x without forming J+ is J+ x, in every dimension."""
    J, e, _ = random_case
    np.testing.assert_allclose(pinv_mv.batch(J, e), bmv(np.linalg.pinv(J), e), atol=1e-9)
    for n, m in ((3, 2), (5, 2), (4, 3), (6, 3)):
        J, x = RNG.normal(size=(B, n, m)), RNG.normal(size=(B, n))
        np.testing.assert_allclose(pinv_mv.batch(J, x), bmv(np.linalg.pinv(J), x), atol=1e-8)


@pytest.mark.parametrize("n, m", [(3, 2), (4, 3), (7, 6)])
def test_a_rank_deficient_J_gives_nan_for_its_own_point_only(n, m):
    J, x = RNG.normal(size=(6, n, m)), RNG.normal(size=(6, n))
    J[2, :, 1] = 0.0  # rank m - 1: J^T J is singular
    J[4, :, 0] = J[4, :, 1] + 1e-3 * RNG.normal(size=n)  # nearly dependent, full rank
    for out in (left_pinv.batch(J), pinv_mv.batch(J, x)):
        assert np.isnan(out[2]).all()
        keep = [0, 1, 3, 4, 5]
        assert np.isfinite(out[keep]).all()
    np.testing.assert_allclose(left_pinv.batch(J)[4], np.linalg.pinv(J[4]), rtol=1e-6)


def test_left_pinv_is_a_left_inverse(random_case):
    J, _, _ = random_case
    m = J.shape[-1]
    np.testing.assert_allclose(
        left_pinv.batch(J) @ J, np.broadcast_to(np.eye(m), (B, m, m)), atol=1e-9
    )


def test_nsa_term_in_range_of_J_and_orthogonal_to_lambda(random_case):
    J, e, nsa = random_case
    lam, J_pinv = nsa.lam(e), left_pinv.batch(J)
    term = term_of(nsa, lam, J)
    assert np.abs(term).max() > 0.1  # the property below is not met by a zero term
    np.testing.assert_allclose(bmv(J @ J_pinv, term), term, atol=1e-9)  # J J+ w = w
    np.testing.assert_allclose(np.einsum("bi,bi->b", lam, term), 0.0, atol=1e-9)


def test_lyapunov_derivative_unchanged_by_nsa(random_case):
    """Vdot = -lambda^T xdot = -kK lambda^T J J+ lambda <= 0, for NSA as for IKC."""
    J, e, nsa = random_case
    ikc = IKC(K=nsa.K, kK=nsa.kK)
    lam = nsa.lam(e)
    f = np.zeros_like(e)
    vdot = {c.name: -np.einsum("bi,bi->b", lam, bmv(J, c.command(e, J, f))) for c in (ikc, nsa)}
    expected = -nsa.kK * np.einsum("bi,bi->b", lam, bmv(J @ left_pinv.batch(J), lam))
    np.testing.assert_allclose(vdot["nsa"], expected, atol=1e-9)
    np.testing.assert_allclose(vdot["ikc"], expected, atol=1e-9)
    assert (vdot["nsa"] <= 1e-12).all()


def test_drift_in_range_is_cancelled(random_case):
    J, e, nsa = random_case
    f = bmv(J, RNG.normal(size=(B, J.shape[-1])))
    xdot = f + bmv(J, nsa.command(e, J, f))
    np.testing.assert_allclose(xdot, bmv(J, nsa.command(e, J, np.zeros_like(f))), atol=1e-9)


def test_sign_of_t_does_not_change_the_command(random_case):
    J, e, nsa = random_case
    lam = nsa.lam(e)
    t = null_direction.batch(J)
    flip = RNG.choice([-1.0, 1.0], size=(B, 1))
    a, b = term_of(nsa, lam, J, t), term_of(nsa, lam, J, flip * t)
    assert np.abs(a).max() > 0.1
    np.testing.assert_array_equal(flip.min(), -1.0)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_switch_when_lambda_parallel_to_t():
    """Exactly in the null space IKC commands nothing; NSA's switch gives a finite,
    non-zero command that keeps Vdot <= 0 and moves the state."""
    heading = np.full(4, np.pi / 3)
    J = unicycle_J(heading)
    t = np.stack([-np.sin(heading), np.cos(heading), np.zeros(4)], axis=1)
    e = t * np.array([[0.5], [-1.0], [2.0], [1e-3]])
    nsa = NSA(K=(1, 1, 1))
    u_ikc = IKC(K=(1, 1, 1)).command(e, J, np.zeros_like(e))
    u = nsa.command(e, J, np.zeros_like(e))
    np.testing.assert_allclose(u_ikc, 0.0, atol=1e-12)
    assert np.isfinite(u).all() and (np.linalg.norm(u, axis=1) > 0).all()
    # Vdot = -lambda^T J u: exactly zero here, since IKC's part is zero and the escape
    # term is orthogonal to lambda
    np.testing.assert_allclose(bdot(e, bmv(J, u)), 0.0, atol=1e-12)
    # At the goal the command is zero, not merely finite.
    np.testing.assert_array_equal(nsa.command(np.zeros((1, 3)), J[:1], np.zeros((1, 3))), 0.0)


def test_escape_switch_is_lyapunov_neutral_inside_the_cone():
    """Anywhere inside the widest escape cone, |P lambda| <= sin(a) |lambda|, and not only
    at lambda || t, the NSA term does no work on V: Vdot is IKC's -kK |P lambda|^2."""
    J = RNG.normal(size=(B, 3, 2))
    J_pinv = left_pinv.batch(J)
    t = null_direction.batch(J)
    P = J @ J_pinv
    a = MAX_SWITCH_ANGLE
    inside = bmv(P, RNG.normal(size=(B, 3)))  # a direction in range(J), of random length
    inside *= (
        RNG.uniform(0.05, 0.99, size=(B, 1))
        * np.tan(a)
        / np.linalg.norm(inside, axis=1, keepdims=True)
    )
    lam = (t + inside) * RNG.uniform(0.1, 3.0, size=(B, 1)) * RNG.choice([-1, 1], (B, 1))
    assert (np.linalg.norm(bmv(P, lam), axis=1) <= np.sin(a) * np.linalg.norm(lam, axis=1)).all()
    nsa = NSA(K=(1.0, 1.0, 1.0), kK=0.7, kN=3.0, switch_angle=a)
    vdot = -bdot(lam, bmv(J, nsa.command(lam, J, np.zeros_like(lam))))
    expected = -nsa.kK * np.linalg.norm(bmv(P, lam), axis=1) ** 2
    np.testing.assert_allclose(vdot, expected, atol=1e-9)
    term = cross_term(lam, t, J, nsa.orient_band, a)
    np.testing.assert_allclose(np.linalg.norm(term, axis=1), np.linalg.norm(lam, axis=1))


def test_drift_outside_range_gives_the_stated_lyapunov_derivative(random_case):
    """With a drift f that has a null component, Vdot = -kK |P lambda|^2 - (t^T lambda)
    (t^T f) for IKC and NSA alike: the docstrings' and docs/method.md's formula."""
    J, e, nsa = random_case
    f = RNG.normal(size=e.shape)
    J_pinv = left_pinv.batch(J)
    t, lam = null_direction.batch(J), nsa.lam(e)
    expected = -nsa.kK * np.linalg.norm(bmv(J @ J_pinv, lam), axis=1) ** 2 - bdot(t, lam) * bdot(
        t, f
    )
    assert (expected > 1e-3).any()  # the drift can make V grow: the formula has no sign
    for c in (nsa, IKC(K=nsa.K, kK=nsa.kK)):
        vdot = -bdot(lam, f + bmv(J, c.command(e, J, f)))
        np.testing.assert_allclose(vdot, expected, atol=1e-9)


def test_gamma_law_is_pinned():
    """gamma w = |lambda| sat(t^T lambda / (delta |lambda|)) (lambda x t) / |lambda x t|,
    written out independently of the implementation: a sign-only or constant gamma fails."""
    J = RNG.normal(size=(B, 3, 2))
    t = null_direction.batch(J)
    lam = RNG.normal(size=(B, 3)) * RNG.uniform(0.01, 5.0, size=(B, 1))
    delta = 0.1
    norm = np.linalg.norm(lam, axis=1, keepdims=True)
    sat = np.clip(bdot(t, lam)[:, None] / (delta * norm), -1.0, 1.0)
    lxt = np.cross(lam, t)
    expected = norm * sat * lxt / np.linalg.norm(lxt, axis=1, keepdims=True)
    assert (np.abs(sat) < 1).mean() > 0.05 and (np.abs(sat) == 1).mean() > 0.5  # both regimes
    np.testing.assert_allclose(cross_term(lam, t, J, delta, 1e-9), expected, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("controller", [IKC(K=(1, 1, 1)), NSA(K=(1, 1, 1))])
def test_a_singular_J_fails_its_own_point_only(controller):
    J = RNG.normal(size=(5, 3, 2))
    J[2, :, 1] = 0.0  # rank one: J^T J is singular
    e = RNG.normal(size=(5, 3))
    u = controller.command(e, J, np.zeros_like(e))
    assert np.isnan(u[2]).all()
    keep = [0, 1, 3, 4]
    np.testing.assert_allclose(
        u[keep], controller.command(e[keep], J[keep], np.zeros((4, 3))), atol=1e-12
    )


def test_nsa_escapes_an_exact_trap_and_converges():
    x0 = np.array([[1.0 * -np.sin(np.pi / 3), 1.0 * np.cos(np.pi / 3), np.pi / 3]])
    cfg = dict(K=(1, 1, 1), kK=0.5)
    stuck = simulate(UNICYCLE, IKC(**cfg).command, x0, TARGET, horizon=10)
    np.testing.assert_allclose(stuck, x0, atol=1e-12)
    assert converged_from(NSA(**cfg, kN=3.0).command, x0) == 1.0


def test_orientation_towards_lambda_is_what_converges():
    """The sign choice of docs/method.md: t oriented towards lambda converges from the
    Fig. 1 grid; the opposite orientation, the same term negated, does not."""
    x0 = BENCH.with_overrides(size=7).initial_states(UNICYCLE)
    nsa = NSA(K=(1, 1, 1), kK=0.5, kN=3.0)

    def opposite(e, J, f):
        lam, J_pinv = nsa.lam(e), left_pinv.batch(J)
        term = cross_term(lam, null_direction.batch(J), J, nsa.orient_band, nsa.switch_angle)
        return bmv(J_pinv, nsa.kK * lam - nsa.kN * term - f)

    assert converged_from(nsa.command, x0) == 1.0
    assert converged_from(opposite, x0) < 0.2
    assert converged_from(IKC(K=(1, 1, 1), kK=0.5).command, x0) < 0.1


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(K=(1, 1)),
        dict(K=(1, -1, 1)),
        dict(K=(1, 1, 1), kK=0),
        dict(K=(1, 1, 1), kN=-1),
        dict(K=(1, 1, 1), orient_band=0),
        dict(K=(1, 1, 1), switch_angle=2.0),
        dict(K=(1, 1, 1), switch_angle=MAX_SWITCH_ANGLE * 1.01),
        dict(K=(1, 1, 1), kN="fast"),
        dict(K="111"),
        dict(K=(1, True, 1)),
    ],
)
def test_bad_gains_rejected(kwargs):
    with pytest.raises(ValueError):
        NSA(**kwargs).command(np.ones((1, 3)), unicycle_J(np.zeros(1)), np.zeros((1, 3)))


@pytest.mark.parametrize("n", [3, 7])
def test_cross_product_identities(n):
    """The 7-D cross product (from the octonions) has the 3-D one's defining properties."""
    a, b, c = RNG.normal(size=(3, B, n))
    x = cross(a, b)
    np.testing.assert_allclose(bdot(x, a), 0.0, atol=1e-12)
    np.testing.assert_allclose(bdot(x, b), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        bdot(x, x), bdot(a, a) * bdot(b, b) - bdot(a, b) ** 2, rtol=1e-10, atol=1e-12
    )
    np.testing.assert_allclose(cross(b, a), -x, atol=1e-12)  # antisymmetric
    s, r = RNG.normal(size=(2, B, 1))
    np.testing.assert_allclose(cross(s * a + r * c, b), s * x + r * cross(c, b), atol=1e-10)
    if n == 3:
        np.testing.assert_allclose(x, np.cross(a, b), atol=1e-12)
    else:  # the structure constants' sum, as an einsum
        for table in (OCTONION, cross_table(7, SLOTS)):
            np.testing.assert_allclose(
                cross(a, b, table), np.einsum("bi,bj,ijk->bk", a, b, table), atol=1e-12
            )


def test_relabelled_cross_product_keeps_the_identities_and_pairs_other_planes():
    """cross_table(slots) is a cross product (orthogonal to both factors, the norm
    identity) that differs from the state-order one: about e_rz (slot 3 here) it pairs
    rx with ry, where the octonions in the state's order pair rx with the wrist."""
    a, b = RNG.normal(size=(2, B, 7))
    x = cross(a, b, cross_table(7, SLOTS))
    np.testing.assert_allclose(bdot(x, a), 0.0, atol=1e-12)
    np.testing.assert_allclose(bdot(x, b), 0.0, atol=1e-12)
    np.testing.assert_allclose(
        bdot(x, x), bdot(a, a) * bdot(b, b) - bdot(a, b) ** 2, rtol=1e-10, atol=1e-12
    )
    e = np.eye(7)[None]
    rz_x_rx = cross(e[:, 2], e[:, 0], cross_table(7, SLOTS))[0]
    assert np.abs(rz_x_rx).argmax() == 1 and abs(rz_x_rx[1]) == 1.0  # +-ry
    assert np.abs(cross(e[:, 2], e[:, 0])[0]).argmax() == 6  # the wrist


@pytest.mark.parametrize(
    "kwargs, n",
    [
        (dict(cross_slots=[0, 1, 2, 3, 4, 5, 5]), 7),
        (dict(cross_slots=[0, 1, 2, 3, 4, 5]), 7),
        (dict(cross_slots=[0, 1, 2, 3, 4, 5, 7]), 7),
        (dict(cross_slots="0123456"), 7),
        (dict(cross_slots=[0, 1, 2, 3, 4, 5, 6], form="skew"), 7),
        (dict(cross_slots=[0, 1, 2]), 3),
    ],
)
def test_bad_cross_slots_rejected(kwargs, n):
    with pytest.raises(ValueError, match="cross_slots|distinct indices"):
        NSA(K=(1.0,) * n, **kwargs).check_dimensions(n, n - 1)


def test_no_cross_product_in_other_dimensions():
    with pytest.raises(ValueError, match="3-D and 7-D"):
        cross(np.ones((1, 4)), np.ones((1, 4)))


def test_nsa_needs_a_one_dimensional_null_space():
    with pytest.raises(ValueError, match="one-dimensional"):
        NSA(K=(1, 1, 1, 1)).command(np.ones((1, 4)), RNG.normal(size=(1, 4, 2)), np.zeros((1, 4)))


# ---- the skew-symmetric form (docs/method.md, "NSA beyond 3-D") ---------------------------
@pytest.mark.parametrize("n", [3, 4, 5])
def test_skew_matrix_identities(n):
    """S = J Omega J^T is skew, J J+ S = S, S t = 0, lambda^T S lambda = 0 (eqs 3-9)."""
    J = RNG.normal(size=(B, n, n - 1))
    J_pinv = left_pinv.batch(J)
    t = null_direction.batch(J)
    omega = NSA(K=(1.0,) * n, form="skew").skew_form(n, n - 1)
    S = J @ omega @ np.swapaxes(J, 1, 2)
    lam = RNG.normal(size=(B, n))
    assert np.abs(S).max() > 0.1
    np.testing.assert_allclose(S, -np.swapaxes(S, 1, 2), atol=1e-12)
    np.testing.assert_allclose(J @ J_pinv @ S, S, atol=1e-9)
    np.testing.assert_allclose(bmv(S, t), 0.0, atol=1e-9)
    np.testing.assert_allclose(bdot(lam, bmv(S, lam)), 0.0, atol=1e-9)
    d = skew_direction.batch(lam, t, J, omega)
    np.testing.assert_allclose(np.abs(d), np.abs(bmv(S, lam)), atol=1e-12)


def test_skew_form_is_the_cross_product_in_3d():
    """s S lambda / |S lambda| = (lambda x t) / |lambda x t| exactly, and so the terms."""
    J = RNG.normal(size=(B, 3, 2))
    t = null_direction.batch(J) * RNG.choice([-1.0, 1.0], size=(B, 1))
    lam = RNG.normal(size=(B, 3)) * RNG.uniform(0.01, 3.0, size=(B, 1))
    d = skew_direction.batch(lam, t, J, skew_input_form(((0, 1),), 2))
    lxt = np.cross(lam, t)
    np.testing.assert_allclose(
        d / np.linalg.norm(d, axis=1, keepdims=True),
        lxt / np.linalg.norm(lxt, axis=1, keepdims=True),
        atol=1e-9,
    )
    e = RNG.normal(size=(B, 3))
    args = dict(K=(1.0, 2.0, 0.5), kK=0.7, kN=3.0)
    np.testing.assert_allclose(
        NSA(**args, form="skew").command(e, J, 0 * e),
        NSA(**args, form="cross").command(e, J, 0 * e),
        atol=1e-9,
    )


@pytest.mark.parametrize("n", [3, 5])
def test_skew_direction_nonzero_off_the_trap_for_even_m(n):
    """For even m Omega is invertible: S lambda = 0 only where P lambda = 0."""
    J = RNG.normal(size=(B, n, n - 1))
    t = null_direction.batch(J)
    lam = RNG.normal(size=(B, n))
    lam_range = lam - bdot(lam, t)[:, None] * t
    d = skew_direction.batch(lam, t, J, NSA(K=(1.0,) * n, form="skew").skew_form(n, n - 1))
    ratio = np.linalg.norm(d, axis=1) / np.linalg.norm(lam_range, axis=1)
    # |S lambda| >= sigma_min(J)^2 |P lambda| for an orthogonal Omega
    sigma = np.linalg.svd(J, compute_uv=False)[:, -1]
    assert (ratio >= sigma**2 * (1 - 1e-9)).all()


def test_skew_where_j_lambda_in_ker_omega():
    """Odd m: where J^T lambda lies in ker Omega (only the unpaired input sees lambda),
    S lambda = 0 away from P lambda = 0. With a null part, that set is the paired inputs'
    trap, and the escape acts: of the null part's size, in range(S), orthogonal to lambda.
    Without one, the term is zero. Either way Vdot = -kK |P lambda|^2 < 0, IKC's."""
    n = 4
    J = RNG.normal(size=(B, n, 3))
    J_pinv = left_pinv.batch(J)
    t = null_direction.batch(J)
    nsa = NSA(K=(1.0,) * n, kK=0.7, kN=3.0, form="skew", skew_pairs=[[0, 2]])
    omega = nsa.skew_form(n, 3)
    # J^T lambda = c e_1 (input 1, the unpaired one): lambda = a t + J (J^T J)^-1 c e_1
    c = RNG.uniform(0.5, 2.0, size=(B, 1)) * np.eye(3)[1]
    a = RNG.uniform(0.5, 2.0, size=(B, 1)) * RNG.choice([-1.0, 1.0], size=(B, 1))
    unpaired = bmv(np.swapaxes(J_pinv, 1, 2), c)
    for lam, null in ((a * t + unpaired, True), (unpaired, False)):
        np.testing.assert_allclose(skew_direction.batch(lam, t, J, omega), 0.0, atol=1e-9)
        term = term_of(nsa, lam, J)
        if null:
            np.testing.assert_allclose(np.linalg.norm(term, axis=1), np.abs(a[:, 0]), rtol=1e-9)
            np.testing.assert_allclose(bmv(paired_projector.batch(J, omega), term), term, atol=1e-9)
            np.testing.assert_allclose(bdot(lam, term), 0.0, atol=1e-9)
        else:
            np.testing.assert_allclose(term, 0.0, atol=1e-12)
        vdot = -bdot(lam, bmv(J, nsa.command(lam, J, np.zeros_like(lam))))
        expected = -nsa.kK * np.linalg.norm(bmv(J @ J_pinv, lam), axis=1) ** 2
        np.testing.assert_allclose(vdot, expected, atol=1e-9)
        assert (vdot < 0).all()


@pytest.mark.parametrize("n", [4, 5])
def test_skew_escape_acts_through_the_paired_inputs(n):
    """At lambda || t the escape direction lies in range(S) (the paired inputs' columns),
    in range(J), orthogonal to lambda: the skew term can act once lambda has left."""
    J = RNG.normal(size=(50, n, n - 1))
    t = null_direction.batch(J)
    nsa = NSA(K=(1.0,) * n, form="skew", skew_pairs=[[0, 2]])
    omega = nsa.skew_form(n, n - 1)
    lam = t * RNG.uniform(0.5, 2.0, size=(50, 1))
    term = term_of(nsa, lam, J)
    np.testing.assert_allclose(np.linalg.norm(term, axis=1), np.linalg.norm(lam, axis=1))
    np.testing.assert_allclose(bmv(paired_projector.batch(J, omega), term), term, atol=1e-9)
    np.testing.assert_allclose(bdot(lam, term), 0.0, atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, n, match",
    [
        (dict(form="wedge"), 4, "form must be one of"),
        (dict(form="cross"), 4, "3-D and 7-D"),
        (dict(form="cross", skew_pairs=[[0, 1]]), 3, "not cross"),
        (dict(skew_pairs=[[0, 1]]), 3, "cross product here"),
        (dict(skew_pairs=[[0, 1], [1, 2]]), 4, "disjoint"),
        (dict(skew_pairs=[[0, 0]]), 4, "disjoint"),
        (dict(skew_pairs=[[0, 3]]), 4, "inputs 0..2"),
        (dict(skew_pairs=[]), 4, "disjoint"),
        (dict(skew_pairs=[[0, True]]), 4, "disjoint"),
        (dict(skew_pairs=[[0, 1.0]]), 4, "disjoint"),
        (dict(skew_pairs="02"), 4, "disjoint"),
    ],
)
def test_bad_skew_options_rejected(kwargs, n, match):
    with pytest.raises(ValueError, match=match):
        NSA(K=(1.0,) * n, **kwargs).check_dimensions(n, n - 1)


def test_skew_term_does_not_depend_on_how_pairs_are_written():
    """A single pair written (j, i), or pairs listed in another order, give the same term:
    Omega carries the sign of the permutation that lists the paired inputs first. (Turning
    one of several pairs round does change it: the pairs' relative senses are a choice.)"""
    for n, forms in (
        (4, [[[0, 2]], [[2, 0]]]),
        (5, [[[1, 3]], [[3, 1]]]),
        (5, [[[0, 2], [1, 3]], [[1, 3], [0, 2]]]),
        (7, [[[0, 1], [2, 3], [4, 5]], [[4, 5], [0, 1], [2, 3]]]),
    ):
        J, lam = RNG.normal(size=(B, n, n - 1)), RNG.normal(size=(B, n))
        a, b = (term_of(NSA(K=(1.0,) * n, form="skew", skew_pairs=p), lam, J) for p in forms)
        assert np.abs(a).max() > 0.1
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_skew_nsa_converges_on_the_heave_vehicles_kinematic_twin():
    """Example 2 without the physics: the 4-state vehicle with heave from its default grid.
    NSA's skew form pairing (surge, yaw) converges from nearly every start, IKC from few;
    the other orientation (the term negated) does not converge."""
    cls = get_system("underwater_heave")
    system, bench = cls(), default_benchmark(cls)
    x0 = bench.initial_states(system)[:, : system.n]
    target, tol = bench.target_state(system), bench.tolerances(system)

    def rate(controller):
        x = simulate(system, controller.command, x0, target, bench.horizon, dt=0.02)
        return converged(system, target, x, tol).mean()

    gains = dict(K=(1.0,) * 4, kK=0.2)
    assert rate(NSA(**gains, kN=1.2, skew_pairs=[[0, 2]])) >= 0.95
    assert rate(NSA(**gains, kN=1.2, skew_pairs=[[0, 2]], orientation="away")) < 0.2
    assert rate(IKC(**gains)) < 0.2


@pytest.mark.parametrize("n", [3, 7])
def test_range_slide_does_no_work_on_v_and_lowers_the_barrier(n):
    """The slide is -grad W projected off J^T lambda: lambda^T J u_slide = 0 (NSA's Vdot
    unchanged, to rounding) and grad W^T u_slide <= 0 (the barrier does not rise)."""
    m = n - 1
    J = RNG.normal(size=(B, n, m))
    lam = RNG.normal(size=(B, n))
    grad = RNG.normal(size=(B, m)) * RNG.uniform(0.0, 3.0, size=(B, 1))
    slide = range_slide.batch(J, lam, grad)
    assert np.abs(slide).max() > 0.1
    np.testing.assert_allclose(bdot(lam, bmv(J, slide)), 0.0, atol=1e-9)
    assert (bdot(grad, slide) <= 1e-12).all()
    np.testing.assert_allclose(range_slide.batch(J, lam, np.zeros_like(grad)), 0.0)


def test_nsa_adds_the_range_slide_only_with_a_range_gain_and_a_barrier():
    J = RNG.normal(size=(B, 3, 2))
    e = RNG.normal(size=(B, 3))
    f = np.zeros_like(e)
    grad = RNG.normal(size=(B, 2))
    limits = InputLimits(
        np.broadcast_to(np.eye(2), (B, 2, 2)), f[:, :2], -f[:, :2] - 9, f[:, :2] + 9
    )
    plain, ranged = NSA(K=(1, 1, 1)), NSA(K=(1, 1, 1), range_gain=0.5)
    with_grad = limits._replace(range_gradient=grad)
    np.testing.assert_array_equal(ranged.command(e, J, f, limits), plain.command(e, J, f))
    np.testing.assert_array_equal(plain.command(e, J, f, with_grad), plain.command(e, J, f))
    np.testing.assert_allclose(
        ranged.command(e, J, f, with_grad),
        plain.command(e, J, f) + range_slide.batch(J, plain.lam(e), 0.5 * grad),
        atol=1e-12,
    )
    with pytest.raises(ValueError, match="range_gain"):
        NSA(K=(1, 1, 1), range_gain=-1.0)


# This package's own laws, not a third party's registered beside them.
BUILT_IN = [k for k in controller_names() if controller_class(k).__module__.startswith("nsa.")]


@pytest.mark.parametrize("kind", BUILT_IN)
def test_every_built_in_law_gives_a_point_what_the_batch_gives_it(kind):
    """Each law is written once, per point, and run batched: a batch's commands are, bit for
    bit, those of its points one by one (on the unicycle's J, which every law takes), the
    QP's too, with limits that bind and a barrier gradient."""
    cls = controller_class(kind)
    controller = cls(K=(1.0, 2.0, 0.5)) if issubclass(cls, Controller) else cls()
    x = RNG.uniform(-2.0, 2.0, size=(64, 3))
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    f = 0.1 * RNG.normal(size=e.shape)
    ones = np.ones((64, 2))
    limits = InputLimits(np.broadcast_to(np.eye(2), (64, 2, 2)), 0 * ones, -ones, ones, ones)

    def command(*args):  # a planner on a model of its own, as in an episode of its own
        model = (UNICYCLE.prediction(None, TARGET, 0.02),) if controller.predicts else ()
        u = controller.command(*args, *model)
        return u[0] if isinstance(u, tuple) else u

    u = command(e, J, f, limits)
    for i in range(len(e)):
        one = command(e[i : i + 1], J[i : i + 1], f[i : i + 1], limits.take(i))
        np.testing.assert_array_equal(one[0], u[i])


HEAP_CHECK = """
import sys

import numpy as np
from numba.core.runtime import rtsys
from nsa.control import NSA, Controller, InputLimits, controller_class
from nsa.systems import Unicycle

KINDS = sys.argv[1:]  # the built-in laws
rng = np.random.default_rng(0)
unicycle = Unicycle()


def case(controller, n, m, e=None, J=None, grad=False):
    def call(B):
        ee = rng.normal(size=(B, n)) if e is None else np.broadcast_to(e, (B, n))
        JJ = rng.normal(size=(B, n, m)) if J is None else np.broadcast_to(J, (B, n, m))
        ones = np.ones((B, m))
        limits = InputLimits(np.broadcast_to(np.eye(m), (B, m, m)), 0 * ones, -ones, ones,
                             ones if grad else None)
        model = (unicycle.prediction(None, np.zeros(n), 0.02),) if controller.predicts else ()
        controller.command(ee, JJ, 0.1 * rng.normal(size=(B, n)), limits, *model)
    return call


x = rng.uniform(-2.0, 2.0, size=(1, 3))
J0 = unicycle.jacobian(np.zeros((1, 3)))[0]  # its null direction: (0, 1, 0)
cases = {
    kind: case(cls(K=(1.0, 2.0, 0.5)) if issubclass(cls, Controller) else cls(), 3, 2,
               unicycle.error(np.zeros(3), x)[0], unicycle.jacobian(x)[0], grad=True)
    for kind, cls in ((k, controller_class(k)) for k in KINDS)
}
cases["nsa escape"] = case(NSA(K=(1, 1, 1)), 3, 2, np.array([0.0, 1.0, 0.0]), J0)
cases["nsa range slide"] = case(NSA(K=(1, 1, 1), range_gain=0.5), 3, 2, grad=True)
cases["nsa skew, odd m"] = case(NSA(K=(1,) * 4), 4, 3)
cases["nsa skew, odd m, escape"] = case(
    NSA(K=(1,) * 4), 4, 3, np.array([0.0, 0.0, 1.0, 1.0]), np.eye(4)[:, [0, 1, 3]])
cases["nsa skew"] = case(NSA(K=(1,) * 5), 5, 4)
cases["nsa 7-D"] = case(NSA(K=(1,) * 7), 7, 6)
for name, call in cases.items():
    call(1)  # compiled, or loaded from the cache: that allocates, once
    counts = []
    for B in (1, 40):
        before = rtsys.get_allocation_stats().alloc
        call(B)
        counts.append(rtsys.get_allocation_stats().alloc - before)
    print(name, counts[1] - counts[0])
"""


def test_the_compiled_laws_take_nothing_from_the_heap_per_point(tmp_path):
    """Every built-in law keeps its per-point temporaries on the stack (nsa.core.compiled.scratch):
    a batch of 40 points makes as many heap allocations in numba's runtime as one point
    does, through every branch (the escape, the range slide, the skew form with an unpaired
    input, 7-D). A heap array per point costs more than the maths of a small law."""
    script = tmp_path / "heap.py"
    script.write_text(HEAP_CHECK)
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    proc = subprocess.run(
        [sys.executable, str(script), *BUILT_IN],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    extra = dict(line.rsplit(" ", 1) for line in proc.stdout.splitlines())
    assert len(extra) >= len(BUILT_IN) + 6, proc.stdout
    assert all(v == "0" for v in extra.values()), extra
