"""NSA-QP: the NSA command as a QP under the actuators' limits."""

import warnings

import numpy as np
import pytest
from test_qp_solve import clarabel

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.control import NSA, NSAQP, InputLimits
from nsa.core.linalg import bdot, bmv, left_pinv, null_direction
from nsa.run.rollout import rollout
from nsa.systems import get_system

RNG = np.random.default_rng(11)
B = 300
GAINS = dict(K=(1.0, 2.0, 0.5), kK=0.7, kN=3.0)


def random_case(bound):
    J = RNG.normal(size=(B, 3, 2))
    e = RNG.normal(size=(B, 3)) * RNG.uniform(0.1, 2.0, size=(B, 1))
    G = np.broadcast_to(np.array([[1.0, -0.5], [1.0, 0.5]]), (B, 2, 2))  # a wheel map
    lim = InputLimits(G, np.zeros((B, 2)), np.full(2, -bound), np.full(2, bound))
    return J, e, lim


def test_without_binding_limits_it_is_nsa():
    J, e, lim = random_case(1e6)
    f = np.zeros_like(e)
    u, events = NSAQP(**GAINS).command(e, J, f, lim)
    np.testing.assert_allclose(u, NSA(**GAINS).command(e, J, f), rtol=1e-10, atol=1e-12)
    assert not events["qp_fallback"].any()


def test_on_the_null_line_without_binding_limits_it_is_nsa():
    """lambda on t to rounding: lambda^T J is rounding, its direction noise. As a row it
    would be a halfspace through 0 that cuts NSA's escape at random (half of these points
    moved); the row is zero there, and NSA-QP is NSA."""
    J, _, lim = random_case(1e6)
    e = (2.0 * null_direction.batch(J) + 1e-16 * RNG.normal(size=(B, 3))) / GAINS[
        "K"
    ]  # lambda = K e
    f = np.zeros_like(e)
    u, events = NSAQP(**GAINS).command(e, J, f, lim)
    np.testing.assert_allclose(u, NSA(**GAINS).command(e, J, f), rtol=1e-8, atol=1e-10)
    assert not events["qp_fallback"].any()


def test_binding_limits_are_met_and_v_does_not_grow():
    J, e, lim = random_case(0.3)
    f = np.zeros_like(e)
    qp = NSAQP(**GAINS)
    u, events = qp.command(e, J, f, lim)
    ctrl = bmv(lim.G, u)
    assert (np.abs(bmv(lim.G, NSA(**GAINS).command(e, J, f))) > 0.3).any(axis=1).mean() > 0.3
    assert (ctrl >= lim.lo - 1e-9).all() and (ctrl <= lim.hi + 1e-9).all()
    vdot = -bdot(qp.lam(e), f + bmv(J, u))
    assert (vdot <= 1e-9).all()
    assert not events["qp_fallback"].any()


def test_the_batched_solution_is_clarabels():
    J, e, lim = random_case(0.3)
    f = RNG.normal(size=e.shape) * 0.05
    qp = NSAQP(**GAINS)
    u, events = qp.command(e, J, f, lim)
    lam, r = qp.target_rate(e, J, f)
    J_pinv = left_pinv.batch(J)
    A = np.concatenate([lim.G, -lim.G], axis=1)  # lo <= G u + c <= hi, all bounds finite
    b = np.concatenate([lim.hi - lim.c, lim.c - lim.lo], axis=1)
    for i in np.flatnonzero(~events["qp_fallback"])[:25]:
        # min |J u - r|^2 + eps s |u - u*|^2, written out without the implementation's H, g
        scale = (J[i] ** 2).sum() / 2
        star = J_pinv[i] @ r[i]
        H = 2 * (J[i].T @ J[i] + qp.eps * scale * np.eye(2))
        g = -2 * (J[i].T @ r[i] + qp.eps * scale * star)
        Ai = np.vstack([A[i], -(lam[i] @ J[i])[None]])
        bi = np.append(b[i], lam[i] @ f[i])
        ref = clarabel(H, g, Ai, bi)
        np.testing.assert_allclose(u[i], ref, atol=1e-6)


def test_a_qpsolvers_back_end_gives_the_batched_solution():
    """solver = "clarabel": the same QPs through qpsolvers, point by point, as a reference."""
    J, e, lim = random_case(0.3)
    f = RNG.normal(size=e.shape) * 0.05
    n = 20
    J, e, f = J[:n], e[:n], f[:n]
    lim = InputLimits(lim.G[:n], lim.c[:n], lim.lo, lim.hi)
    batched, ev = NSAQP(**GAINS).command(e, J, f, lim)
    ref, ev_ref = NSAQP(**GAINS, solver="clarabel").command(e, J, f, lim)
    ok = ~ev["qp_fallback"] & ~ev_ref["qp_fallback"]
    assert ok.sum() >= n - 2
    np.testing.assert_allclose(batched[ok], ref[ok], atol=1e-6)


def test_an_infeasible_point_falls_back_and_is_flagged():
    """A drift the limits cannot cancel makes the Lyapunov row infeasible for that point:
    its command is NSA's (the runner then limits it), flagged; the others are solved."""
    J, e, lim = random_case(0.3)
    f = np.zeros_like(e)
    f[4] = -50.0 * NSAQP(**GAINS).lam(e)[4]  # drift straight up V's gradient
    u, events = NSAQP(**GAINS).command(e, J, f, lim)
    assert events["qp_fallback"][4] and events["qp_fallback"].sum() == 1
    np.testing.assert_allclose(u[4], NSA(**GAINS).command(e[4:5], J[4:5], f[4:5])[0])


def test_at_the_trap_the_qp_is_solved_within_the_limits_as_clarabel_solves_it(tight):
    """lambda || t (heading 0, e = (0, 2, 0)): the Lyapunov row -lambda^T J is exactly zero,
    the QP still feasible. It is solved, without a fallback or a warning, to Clarabel's
    answer: no escape command beyond the wheels' limits handed to the runner."""
    bench, system = tight
    qp = bench.build_controllers()["nsa_qp"]
    x = np.array([[0.0, -2.0, 0.0], [0.0, -2.0, 1e-9]])  # the trap, and a hair beside it
    e, J, f = system.error(np.zeros(3), x), system.jacobian(x), np.zeros_like(x)
    G = np.broadcast_to(system.input_map, (2, 2, 2))
    r = system.model.actuator_ctrlrange
    lim = InputLimits(G, np.zeros((2, 2)), np.tile(r[:, 0], (2, 1)), np.tile(r[:, 1], (2, 1)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u, events = qp.command(e, J, f, lim)
    assert not events["qp_fallback"].any()
    wheels = bmv(lim.G, u)
    assert (np.abs(wheels) <= r[:, 1] + 1e-9).all()
    ref, ev_ref = NSAQP(**{**qp.params(), "solver": "clarabel"}).command(e, J, f, lim)
    assert not ev_ref["qp_fallback"].any()
    np.testing.assert_allclose(u, ref, atol=1e-6)


@pytest.fixture(scope="module")
def tight():
    cls = get_system("unicycle")
    bench = load_benchmark(benchmark_path(cls, "tight_limits"))
    return bench, bench.make_system(cls)


def test_tight_limits_benchmark_halves_the_wheel_speed(tight):
    bench, system = tight
    np.testing.assert_allclose(system.model.actuator_ctrlrange, [[-10, 10], [-10, 10]])
    assert get_system("unicycle")().model.actuator_ctrlrange[0, 1] == 20.0


def test_in_the_loop_the_qp_command_needs_no_limiting(tight):
    """NSA-QP's wheel commands are inside the halved range by themselves: what the runner
    writes equals G u; clipping per wheel ("clip") is what nsa_clip gets."""
    bench, system = tight
    controllers = bench.build_controllers()
    x0 = bench.with_overrides(size=3).initial_states(system)
    target, tol = bench.target_state(system), bench.tolerances(system)
    seen = []
    r = rollout(
        system,
        controllers["nsa_qp"],
        x0,
        target,
        1.0,
        tol,
        progress=False,
        observer=lambda k, batch, d: seen.append(batch.ctrl.copy()),
    )
    ctrl = np.array(seen[1:])
    assert (np.abs(ctrl) <= 10 + 1e-9).all() and (np.abs(ctrl) >= 10 - 1e-6).any()
    assert r.records["event_qp_fallback"].sum() == 0
    assert r.records["saturation"].max() > 0  # on its bounds: saturated, counted
    clipped = []
    rollout(
        system,
        controllers["nsa_clip"],
        x0,
        target,
        0.2,
        tol,
        limiting="clip",
        progress=False,
        observer=lambda k, batch, d: clipped.append(batch.ctrl.copy()),
    )
    assert (np.abs(np.array(clipped)) <= 10).all()


def test_bad_qp_gains_rejected():
    with pytest.raises(ValueError):
        NSAQP(K=(1, 1, 1), eps=0)
    with pytest.raises(ValueError, match="lyapunov must be true or false"):
        NSAQP(K=(1, 1, 1), lyapunov=1)
    with pytest.raises(ValueError, match="solver must be one of batched, clarabel"):
        NSAQP(K=(1, 1, 1), solver="cvxopt-nope")
