"""The unicycle's polar baselines: their coordinates obey the published kinematics, and the
laws stabilise the ideal unicycle (no MuJoCo) as their papers prove."""

import numpy as np
import pytest

from nsa.control import Aicardi, Astolfi, JacobianTranspose
from nsa.control.unicycle_polar import polar_error
from nsa.core.linalg import wrap_angle as wrap
from nsa.run.kinematic import converged, simulate
from nsa.systems import get_system

UNICYCLE = get_system("unicycle")()
TARGET = np.array([0.5, -1.0, np.deg2rad(120.0)])


def starts(n=64, seed=0):
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-3, 3, (n, 2)), rng.uniform(-np.pi, np.pi, n)]


def test_polar_coordinates_follow_the_kinematics_the_laws_are_built_on():
    x = starts(200)
    u = np.random.default_rng(1).uniform(-1, 1, (200, 2))
    h = 1e-6
    J = UNICYCLE.jacobian(x)
    x2 = x + h * np.einsum("bij,bj->bi", J, u)
    (r1, a1, t1), (r2, a2, t2) = (
        np.array(
            [polar_error(e, J) for e, J in zip(UNICYCLE.error(TARGET, y), UNICYCLE.jacobian(y))]
        ).T
        for y in (x, x2)
    )
    v, w = u.T
    assert np.allclose((r2 - r1) / h, -v * np.cos(a1), atol=1e-4)
    assert np.allclose(wrap(a2 - a1) / h, -w + v * np.sin(a1) / r1, atol=1e-3)
    assert np.allclose(wrap(t2 - t1) / h, v * np.sin(a1) / r1, atol=1e-3)


@pytest.mark.parametrize("law", [Aicardi(k_v=0.5, k_a=2.0, h=4.0), Astolfi()])
def test_the_laws_stabilise_the_ideal_unicycle(law):
    x = simulate(UNICYCLE, law.command, starts(), TARGET, 40.0, dt=0.01)
    assert converged(UNICYCLE, TARGET, x, np.array([0.01, 1.0])).all()


@pytest.mark.parametrize("law", [Aicardi(k_v=1.0, k_a=2.0, h=4.0), Astolfi(k_rho=1.0)])
def test_within_the_resolution_the_robot_turns_in_place_and_outside_it_is_the_published_law(law):
    """Beyond the goal resolution the command is the published law's; within it, whatever
    the bearing of an error far below the resolution, the robot holds its position and
    turns to the target heading, where the published law's omega jumps with the bearing
    (by k_a pi and more across alpha = +-pi)."""
    published = type(law)(**{**law.params(), "resolution": 0.0})
    x = starts(200, seed=5)
    e, J, f = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x), np.zeros_like(x)
    assert (np.hypot(e[:, 0], e[:, 1]) > law.resolution).all()
    assert np.array_equal(law.command(e, J, f), published.command(e, J, f))
    # errors of 1e-7 m in every direction at a heading error of 0.3 rad
    bearing = np.linspace(-np.pi, np.pi, 64, endpoint=False)
    near = np.c_[1e-7 * np.cos(bearing), 1e-7 * np.sin(bearing), np.full(64, 0.3)]
    Jn = UNICYCLE.jacobian(np.tile(TARGET - [0.0, 0.0, 0.3], (64, 1)))
    u = law.command(near, Jn, np.zeros_like(near))
    assert np.ptp(u, axis=0).max() == 0.0
    # each law's heading gain at theta = 0: omega's slope in alpha there
    turn_gain = law.k_a + law.k_v if isinstance(law, Aicardi) else law.k_alpha
    np.testing.assert_allclose(u[0], [0.0, turn_gain * 0.3], rtol=1e-12)
    assert np.ptp(published.command(near, Jn, np.zeros_like(near))[:, 1]) > 1.0


def test_a_jacobian_of_another_system_is_refused():
    x = starts(4)
    J = UNICYCLE.jacobian(x)
    J[:, 2, 0] = 0.3  # not the unicycle's structure
    with pytest.raises(ValueError, match="unicycle's J"):
        Astolfi().command(UNICYCLE.error(TARGET, x), J, np.zeros_like(x))
    with pytest.raises(ValueError, match="3 states, 2 inputs"):
        Aicardi().check_dimensions(4, 2)
    with pytest.raises(ValueError, match="k_beta < 0"):
        Astolfi(k_beta=0.5)


# ---- the baselines of the tailed robot and the underwater vehicle ---------------------------


def test_aicardi_with_drift_is_the_published_law_less_the_drifts_cancellation():
    # Aicardi et al. (1995), eqs. written out here from the pose itself (not polar_error):
    # v = gamma rho cos(alpha), omega = k alpha + gamma cos(alpha) sin(alpha) / alpha
    # (alpha + h theta); the current w along the heading (c, s) is fed forward: v -= c w_x +
    # s w_y, and the drift has no heading part.
    rng = np.random.default_rng(7)
    x = starts(300, seed=3)
    f = np.c_[rng.uniform(-0.5, 0.5, (300, 2)), np.zeros(300)]
    law = Aicardi(k_v=0.3, k_a=1.7, h=2.5, resolution=0.0)  # the published law
    u = law.command(UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x), f)
    dx, dy = TARGET[0] - x[:, 0], TARGET[1] - x[:, 1]
    rho = np.hypot(dx, dy)
    theta = np.arctan2(dy, dx) - TARGET[2]  # robot -> goal, in the target's frame
    phi = x[:, 2] - TARGET[2]
    alpha = np.angle(np.exp(1j * (theta - phi)))
    theta = np.angle(np.exp(1j * theta))
    c, s = np.cos(x[:, 2]), np.sin(x[:, 2])
    v = 0.3 * rho * np.cos(alpha) - (c * f[:, 0] + s * f[:, 1])
    w = 1.7 * alpha + 0.3 * np.cos(alpha) * np.sin(alpha) / alpha * (alpha + 2.5 * theta)
    assert np.allclose(u, np.c_[v, w], atol=1e-9)


def random_jacobians(B, n=3, m=2, seed=0):
    return np.random.default_rng(seed).normal(size=(B, n, m))


def test_jacobian_transpose_is_the_published_law_and_descends_the_error():
    rng = np.random.default_rng(11)
    J = random_jacobians(200)
    e, f = rng.normal(size=(200, 3)), rng.normal(size=(200, 3))
    law = JacobianTranspose(k=2.5)
    u = law.command(e, J, f)
    # u = k J^T e - J^+ f, J^+ by numpy's SVD pseudo-inverse, one point at a time
    want = np.array([2.5 * Ji.T @ ei - np.linalg.pinv(Ji) @ fi for Ji, ei, fi in zip(J, e, f)])
    assert np.allclose(u, want, atol=1e-9)
    # without drift, V = |e|^2 / 2 with edot = -J u: Vdot = -k |J^T e|^2 <= 0
    u0 = law.command(e, J, np.zeros_like(f))
    vdot = -np.einsum("bi,bij,bj->b", e, J, u0)
    assert np.allclose(vdot, -2.5 * np.sum(np.einsum("bij,bi->bj", J, e) ** 2, axis=1))
    assert (vdot <= 1e-12).all()


@pytest.mark.parametrize("k", [0.0, -1.0, np.inf, np.nan, "1", True])
def test_jacobian_transpose_refuses_bad_gains(k):
    with pytest.raises(ValueError):
        JacobianTranspose(k=k)


@pytest.mark.parametrize("bad", [{"k_v": 0.0}, {"k_a": -1.0}, {"h": np.inf}, {"k_v": "a"}])
def test_aicardi_refuses_bad_gains(bad):
    with pytest.raises(ValueError):
        Aicardi(**bad)


@pytest.mark.parametrize(
    "system, label", [("tailed_robot", "jacobian_transpose"), ("underwater_vehicle", "aicardi")]
)
def test_the_baselines_run_within_the_actuators_limits(system, label):
    # Through the runner, as in the benchmark: every control sent stays in the admissible
    # range of that step (the tail's range-keeping range, the thrusters' ctrlrange).
    from nsa.benchmark import benchmark_path, load_benchmark
    from nsa.run.rollout import rollout

    cls = get_system(system)
    bench = load_benchmark(benchmark_path(cls, "baselines"))
    sys_ = bench.make_system(cls)
    controller = bench.build_controllers()[label]
    x0 = bench.initial_states(sys_)[::97][:3]
    worst, ranges = [], []

    def observer(k, batch, diverged):
        # after step k the controls are step k - 1's, limited to the range of that state
        ctrl = np.asarray(batch.ctrl)
        if ranges:
            lo, hi = ranges[-1][..., 0], ranges[-1][..., 1]
            worst.append(max((lo - ctrl).max(), (ctrl - hi).max()))
        ranges.append(np.array(sys_.control_range(batch)))

    rollout(
        sys_,
        controller,
        x0,
        bench.target_state(sys_),
        0.3,
        bench.tolerances(sys_),
        limiting=bench.limiting(label),
        nthread=1,
        progress=False,
        observer=observer,
    )
    assert max(worst) <= 1e-9
    assert max(worst) > -1e-9  # some control sat on its limit: the check is not vacuous
