"""Properties of IKC and NSA on random Jacobians and on the kinematic unicycle."""

import numpy as np
import pytest

from nsa.control import IKC, NSA
from nsa.control.linalg import bmv, left_pinv, null_direction
from nsa.control.nsa import avoidance_term
from nsa.kinematic import converged, simulate
from nsa.spec import default_benchmark_path, load_benchmark
from nsa.systems import Unicycle

RNG = np.random.default_rng(7)
B = 2000
UNICYCLE = Unicycle()
BENCH = load_benchmark(default_benchmark_path("unicycle"))
TARGET = BENCH.target_state(UNICYCLE)
TOL = BENCH.tolerances(UNICYCLE)


def unicycle_J(heading):
    return UNICYCLE.jacobian(np.stack([0 * heading, 0 * heading, heading], axis=1))


def converged_from(command, x0, horizon=30.0):
    """The fraction of x0 from which the kinematic unicycle converges under `command`."""
    return converged(UNICYCLE, TARGET, simulate(UNICYCLE, command, x0, TARGET, horizon),
                     TOL).mean()


@pytest.fixture
def random_case():
    J = RNG.normal(size=(B, 3, 2))
    e = RNG.normal(size=(B, 3)) * RNG.uniform(0.01, 3.0, size=(B, 1))
    return J, e, NSA(K=(1.0, 2.0, 0.5), kK=0.7, kN=3.0)


def test_null_direction_is_last_left_singular_vector(random_case):
    J, _, _ = random_case
    t = null_direction(J, left_pinv(J))
    U = np.linalg.svd(J)[0]
    np.testing.assert_allclose(np.abs(np.einsum("bi,bi->b", t, U[:, :, -1])), 1.0, atol=1e-9)


def test_left_pinv_is_a_left_inverse(random_case):
    J, _, _ = random_case
    np.testing.assert_allclose(left_pinv(J) @ J, np.broadcast_to(np.eye(2), (B, 2, 2)),
                               atol=1e-9)


def test_nsa_term_in_range_of_J_and_orthogonal_to_lambda(random_case):
    J, e, nsa = random_case
    lam, J_pinv = nsa.lam(e), left_pinv(J)
    term = avoidance_term(lam, null_direction(J, J_pinv), J, J_pinv, nsa.orient_band,
                          nsa.switch_angle)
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
    expected = -nsa.kK * np.einsum("bi,bi->b", lam, bmv(J @ left_pinv(J), lam))
    np.testing.assert_allclose(vdot["nsa"], expected, atol=1e-9)
    np.testing.assert_allclose(vdot["ikc"], expected, atol=1e-9)
    assert (vdot["nsa"] <= 1e-12).all()


def test_drift_in_range_is_cancelled(random_case):
    J, e, nsa = random_case
    f = bmv(J, RNG.normal(size=(B, 2)))
    xdot = f + bmv(J, nsa.command(e, J, f))
    np.testing.assert_allclose(xdot, bmv(J, nsa.command(e, J, np.zeros_like(f))), atol=1e-9)


def test_sign_of_t_does_not_change_the_command(random_case):
    J, e, nsa = random_case
    lam, J_pinv = nsa.lam(e), left_pinv(J)
    t = null_direction(J, J_pinv)
    flip = RNG.choice([-1.0, 1.0], size=(B, 1))
    a = avoidance_term(lam, t, J, J_pinv, nsa.orient_band, nsa.switch_angle)
    b = avoidance_term(lam, flip * t, J, J_pinv, nsa.orient_band, nsa.switch_angle)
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
    assert (np.einsum("bi,bi->b", e, bmv(J, u)) >= -1e-12).all()  # Vdot <= 0
    assert np.isfinite(nsa.command(np.zeros((1, 3)), J[:1], np.zeros((1, 3)))).all()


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
        lam, J_pinv = nsa.lam(e), left_pinv(J)
        term = avoidance_term(lam, null_direction(J, J_pinv), J, J_pinv, nsa.orient_band,
                              nsa.switch_angle)
        return bmv(J_pinv, nsa.kK * lam - nsa.kN * term - f)

    assert converged_from(nsa.command, x0) == 1.0
    assert converged_from(opposite, x0) < 0.2
    assert converged_from(IKC(K=(1, 1, 1), kK=0.5).command, x0) < 0.1


@pytest.mark.parametrize("kwargs", [
    dict(K=(1, 1)), dict(K=(1, -1, 1)), dict(K=(1, 1, 1), kK=0), dict(K=(1, 1, 1), kN=-1),
    dict(K=(1, 1, 1), orient_band=0), dict(K=(1, 1, 1), switch_angle=2.0),
])
def test_bad_gains_rejected(kwargs):
    with pytest.raises(ValueError):
        NSA(**kwargs).command(np.ones((1, 3)), unicycle_J(np.zeros(1)), np.zeros((1, 3)))


def test_nsa_needs_a_one_dimensional_null_space():
    with pytest.raises(ValueError, match="one-dimensional"):
        NSA(K=(1, 1, 1, 1)).command(np.ones((1, 4)), RNG.normal(size=(1, 4, 2)), np.zeros((1, 4)))
