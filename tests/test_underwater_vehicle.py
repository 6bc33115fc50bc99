"""The underwater vehicle: the REMUS 100's published mass and hydrodynamics, the current
through them, its kinematics, its thrust limits, the drift-aware limiting, the parameters
and determinism."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

from nsa.benchmark import benchmark_files, default_benchmark, load_benchmark
from nsa.control import IKC
from nsa.control.limits import actuator_commands, limit_controls, limit_with_drift
from nsa.core.errors import SpecError
from nsa.run.rollout import rollout
from nsa.systems import UnderwaterVehicle
from nsa.systems.underwater_heave import UnderwaterHeave
from nsa.systems.underwater_vehicle import current_field

TARGET = np.array([0.0, 0.0, 0.0])
TOL = np.array([0.05, 2.0])


@pytest.fixture(scope="module")
def uv():
    return UnderwaterVehicle()


def _batch(system, x0):
    batch = mujoco.batch.Batch(system.model, len(x0), nthread=1)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0)
    batch.forward()
    return batch


def _steps(system, batch, n, ctrl=None):
    for _ in range(n):
        if ctrl is not None:
            batch.ctrl[:] = ctrl
        system.before_step(batch)
        batch.step(stage=system.observe_stage)


# The REMUS 100's published numbers (Prestero 2001; the axial drag Allen et al. 2000 as
# calibrated by Fossen 2021), written here apart from the model so that the tests check
# the model against them: mass, Izz, added mass (surge, sway, yaw), coefficients.
MASS, IZZ = 30.48, 3.45
ADDED = {"surge": 0.93, "sway": 35.5, "heave": 35.5, "yaw": 4.88}
PUBLISHED = {"X_uu": -6.11, "X_vr": 35.5, "Y_vv": -131.0, "Y_rr": 0.632, "Y_uv": -28.6,
             "Y_ur": 5.22, "N_vv": -3.18, "N_rr": -94.0, "N_uv": -24.0, "N_ur": -2.00,
             "Z_ww": -131.0, "Z_uw": -28.6}  # fmt: skip


def published_forces(u, v, r):
    """Surge and sway force and yaw moment of the published model, hull axes."""
    c = PUBLISHED
    X = c["X_uu"] * u * abs(u) + c["X_vr"] * v * r
    Y = c["Y_vv"] * v * abs(v) + c["Y_rr"] * r * abs(r) + c["Y_uv"] * u * v + c["Y_ur"] * u * r
    N = c["N_vv"] * v * abs(v) + c["N_rr"] * r * abs(r) + c["N_uv"] * u * v + c["N_ur"] * u * r
    return np.array([X, Y, N])


def test_mass_added_mass_and_coefficients_are_the_published_ones(uv):
    m = uv.model
    assert m.body("hull").mass[0] == pytest.approx(MASS)
    assert m.body("hull").inertia[2] == pytest.approx(IZZ)
    for joint in ("surge", "sway", "yaw"):
        assert m.dof_armature[m.joint(joint).dofadr[0]] == pytest.approx(ADDED[joint])
    for name, value in PUBLISHED.items():
        assert uv.hull.c[name] == pytest.approx(value), name
    assert m.opt.density == 0 and m.opt.viscosity == 0  # no second, MuJoCo fluid model


def _hull_batch(system, headings, hull_velocity, current=None):
    """A Batch at the given headings, moving with the given hull-axis velocities (u, v,
    r) (B, 3) through the water, in a uniform current (speed, direction) or still water."""
    B = len(headings)
    current = np.zeros((B, 2)) if current is None else current
    x0 = np.c_[np.zeros((B, 2)), headings, current]
    batch = _batch(system, x0)
    c, s = np.cos(headings), np.sin(headings)
    w = current[:, :1] * np.c_[np.cos(current[:, 1]), np.sin(current[:, 1])]
    u, v, r = hull_velocity.T
    ground = np.c_[c * u - s * v, s * u + c * v] + w  # world axes
    batch.qvel[:, 0] = c * ground[:, 0] + s * ground[:, 1]  # the slides: hull-aligned
    batch.qvel[:, 1] = -s * ground[:, 0] + c * ground[:, 1]
    batch.qvel[:, 2] = r
    return batch


def test_the_simulated_drag_follows_the_published_curves(uv):
    """Moving at 0.3, 1 and 2 m/s through the water in five directions of the hull's
    axes, and turning at two rates, with no thrust: the force that moves the simulation
    over one step (mass matrix times the change of velocity) is the published model's,
    in still water and in a current (drag acts on the velocity through the water)."""
    cases = [(U * np.cos(b), U * np.sin(b), 0.0) for U in (0.3, 1.0, 2.0)
             for b in np.radians([0, 30, 90, 150, 180])]  # fmt: skip
    cases += [(0.0, 0.0, 0.2), (0.0, 0.0, -0.6)]
    velocity = np.array(cases)
    B = len(velocity)
    headings = np.linspace(-3.0, 3.0, B)
    for current in (None, np.c_[np.full(B, 0.4), np.linspace(0, 6, B)]):
        batch = _hull_batch(uv, headings, velocity, current)
        before = np.array(batch.qvel)
        uv.before_step(batch)  # turns the slides to the heading: they already are
        batch.step(stage=uv.observe_stage)
        inertia = np.array([MASS + ADDED["surge"], MASS + ADDED["sway"], IZZ + ADDED["yaw"]])
        force = inertia * (np.array(batch.qvel) - before) / uv.dt
        expected = np.array([published_forces(*c) for c in velocity])
        np.testing.assert_allclose(force, expected, rtol=1e-6, atol=1e-9)
    # 1 m/s: 6.1 N ahead, 131 N sideways (1:21), no yaw moment on a straight course
    assert expected[5, 0] == pytest.approx(-6.11) and expected[7, 1] == pytest.approx(-131.0)


def test_a_turning_hull_follows_kirchhoffs_equations(uv):
    """Surging, sideslipping and turning at once: the hull-axis velocity after one step
    (the slides turned to the new heading) changes as Fossen's body-frame model says,
    M nudot = -C_RB(nu) nu - C_A(nu) nu + the published drag and lift, whose C_A part the
    coefficients X_vr, Y_ur, N_uv hold: the frozen slides' armature, which gives the
    added mass's inertia only, and the plant's frame term together make up the rest."""
    velocity = np.array([[1.0, 0.1, 0.2], [0.5, -0.2, -0.3], [1.5, 0.05, 0.1]])
    headings = np.array([0.3, -2.0, 1.0])
    batch = _hull_batch(uv, headings, velocity)
    uv.before_step(batch)
    batch.step(stage=uv.observe_stage)
    uv.before_step(batch)  # the slides turned to the new heading: hull axes again
    after = np.array(batch.qvel)
    M = np.array([MASS + ADDED["surge"], MASS + ADDED["sway"], IZZ + ADDED["yaw"]])
    for i, (u, v, r) in enumerate(velocity):
        coriolis = np.array([MASS * v * r, -MASS * u * r, 0.0])  # -C_RB nu, planar
        nudot = (coriolis + published_forces(u, v, r)) / M
        # the step is semi-implicit: the axes turn by the new yaw rate, which moves the
        # frame term by dt^2 rdot u ~ 1e-4; leaving out the plant's frame term A22 r u
        # would move sway by 1e-3
        np.testing.assert_allclose(after[i], velocity[i] + uv.dt * nudot, rtol=0, atol=1.5e-4)


def test_a_passive_hull_drifts_with_the_current(uv):
    """No thrust: the hull is carried along by the water, across its axis (large drag)
    within seconds, along it (small drag) slowly; in still water it stays at rest."""
    x0 = np.array([[0, 0, 0, 0.3, 0.0], [0, 0, 0, 0.3, np.pi / 2], [0, 0, 0, 0.0, 0.0]])
    batch = _batch(uv, x0)
    _steps(uv, batch, 3000)
    early = uv._ground_velocity(batch)
    _steps(uv, batch, 9000)
    v = uv._ground_velocity(batch)
    np.testing.assert_allclose(v[1], [0.0, 0.3], atol=0.01)
    assert 0.3 - v[0, 0] < 0.5 * (0.3 - early[0, 0])  # still closing in, along the axis
    np.testing.assert_allclose(v[0, 0], 0.3, atol=0.06)
    np.testing.assert_allclose(v[2], 0.0, atol=1e-9)


def test_the_slides_follow_the_heading(uv):
    """Added mass acts along the hull's axes: before each step the slides (surge, with
    the small added mass; sway, with the large one) turn to the heading, and the pose
    and ground velocity stay what they were."""
    x0 = np.array([[1.0, -2.0, 0.3, 0.3, 2.0], [0.5, 0.5, -2.0, 0.2, 0.0]])
    batch = _batch(uv, x0)
    _steps(uv, batch, 50, ctrl=np.array([30.0, 10.0]))
    before = uv._position(batch), uv._ground_velocity(batch)
    uv.before_step(batch)
    batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)
    psi = batch.qpos[:, 2]
    axes = batch.expanded("jnt_axis")
    np.testing.assert_allclose(axes[:, 0, :2], np.c_[np.cos(psi), np.sin(psi)], atol=1e-12)
    np.testing.assert_allclose(axes[:, 1, :2], np.c_[-np.sin(psi), np.cos(psi)], atol=1e-12)
    np.testing.assert_allclose(uv._position(batch), before[0], atol=1e-12)
    np.testing.assert_allclose(uv._ground_velocity(batch), before[1], atol=1e-12)
    # the surge slide now carries the body's own speed through the hull's x axis
    u = np.einsum("bk,bk->b", before[1], np.c_[np.cos(psi), np.sin(psi)])
    np.testing.assert_allclose(batch.qvel[:, 0], u, atol=1e-12)


def test_J_against_the_simulated_motion(uv):
    """With the inner loop holding a command u in still water, the ground velocity
    approaches J u (the sideslip of a turning hull aside, small at a slow turn)."""
    rng = np.random.default_rng(1)
    x0 = np.c_[rng.uniform(-2, 2, (4, 2)), rng.uniform(-np.pi, np.pi, 4), np.zeros((4, 2))]
    u = np.c_[rng.uniform(0.2, 0.8, 4), rng.uniform(-0.05, 0.05, 4)]
    batch = _batch(uv, x0)
    for _ in range(400):
        G, c = uv.actuator_map(batch)
        batch.ctrl[:] = limit_controls(
            np.einsum("bij,bj->bi", G, u) + c, uv.model.actuator_ctrlrange
        )[0]
        uv.before_step(batch)
        batch.step(stage=uv.observe_stage)
    obs = uv.observe(batch)
    xdot = np.c_[uv._ground_velocity(batch), batch.qvel[:, 2]]
    np.testing.assert_allclose(xdot, np.einsum("bij,bj->bi", obs.J, u) + obs.f, atol=0.02)


def test_drift_is_the_current_at_the_vehicle():
    """f = (w(x, y), 0): the field's formula, and what observe gives."""
    p = np.array([[1.0, 2.0], [0.0, 0.0], [3.0, 0.0]])
    s, d = np.full(3, 0.4), np.full(3, np.pi / 2)
    np.testing.assert_allclose(
        current_field("uniform", p, s, d, 2.0, np.zeros(2)), [[0, 0.4]] * 3, atol=1e-12
    )
    shear = current_field("shear", p, s, d, 2.0, np.zeros(2))  # across +y is -x
    np.testing.assert_allclose(shear[1], [0, 0.2], atol=1e-12)
    assert shear[0, 1] < 0.2 < shear[2, 1] + 0.2  # weaker at x = 1, stronger at x = 3
    vortex = current_field("vortex", p, s, d, 2.0, np.array([3.0, 0.0]))
    np.testing.assert_allclose(vortex[2], 0.0)  # still at the centre
    np.testing.assert_allclose(np.linalg.norm(vortex[1]), 0.4 * 1.5 * np.exp(-0.625))
    assert vortex[1] @ (p[1] - [3.0, 0.0]) == pytest.approx(0.0)  # tangential
    uv = UnderwaterVehicle(params={"current": "vortex", "current_center": [3.0, 0.0]})
    x0 = np.c_[p, np.zeros(3), s, d]
    batch = _batch(uv, x0)
    f = uv.observe(batch).f
    np.testing.assert_allclose(f[:, :2], vortex, atol=1e-9)
    np.testing.assert_allclose(f[:, 2], 0.0)
    uv.before_step(batch)  # at rest in the field: the drag of the water flowing past
    push = np.array(batch.qfrc_applied)  # heading 0: the slides are the hull's axes
    expected = [published_forces(-wx, -wy, 0.0) for wx, wy in vortex]
    np.testing.assert_allclose(push, expected, rtol=1e-12, atol=1e-12)
    assert (np.einsum("bk,bk->b", push[:2, :2], vortex[:2]) > 0).all()  # pushed along it
    np.testing.assert_allclose(push[2], 0.0)


def test_thrust_limits_are_honoured_and_asymmetric(uv):
    """A large command: every control stays in the thrusters' ranges, which push
    harder forwards than in reverse; and the thrust decides the top speed."""
    lo, hi = uv.model.actuator_ctrlrange.T
    assert (-lo < hi).all()
    x0 = np.array([[0, 0, 0, 0.3, 1.0], [1, 1, 2, 0.0, 0.0]])
    r = rollout(
        uv,
        IKC(K=(5.0, 5.0, 5.0)),
        x0,
        np.array([9.0, -9.0, 3.0]),
        3.0,
        TOL,
        progress=False,
        observer=lambda k, b, d: _in_range(b.ctrl, lo, hi),
    )
    assert r.records["saturation"].max() > 0
    assert hi[0] == pytest.approx(36.4) and lo[0] == pytest.approx(-28.6)  # T200, 12 V
    assert uv.top_speed == pytest.approx(np.sqrt(2 * 36.4 / 6.11))  # 3.45 m/s


def _in_range(ctrl, lo, hi):
    assert (ctrl >= lo - 1e-9).all() and (ctrl <= hi + 1e-9).all()


def test_limits_keep_the_drift_cancelling_part():
    """limit_with_drift scales only the feedback when the feed-forward fits, and falls
    back to scaling the whole where it does not."""
    rng = np.array([[-65.0, 130.0], [-65.0, 130.0]])
    held = np.array([[100.0, 100.0], [140.0, 0.0]])  # the 2nd does not fit
    ctrl = held + np.array([[60.0, -20.0], [10.0, 10.0]])
    out, changed = limit_with_drift(ctrl, held, rng)
    np.testing.assert_allclose(out[0], [130.0, 90.0])  # s = 0.5 on the feedback
    np.testing.assert_allclose(out[1], limit_controls(ctrl[1:], rng)[0][0])
    assert changed.all()
    # the plain scaling would have shrunk the feed-forward too
    assert limit_controls(ctrl[:1], rng)[0][0, 1] < 90.0


def test_actuator_commands_limit_each_point_by_its_own_feed_forward():
    """In range: unchanged to the bit. Out of range: a point keeps its feed-forward, the
    drift's cancellation and its inner loop's offset c (limit_with_drift), drift or not;
    one whose feed-forward alone is out of range is scaled whole (limit_controls); the
    same whatever the other points of its batch."""
    rng = np.array([[-65.0, 130.0], [-65.0, 130.0]])
    G = np.broadcast_to(np.array([[1.0, 1.0], [1.0, -1.0]]), (4, 2, 2))
    c = np.array([[0.0, 0.0], [20.0, -10.0], [3.0, -1.0], [0.0, 0.0]])  # the loops' offsets
    J = np.broadcast_to(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]), (4, 3, 2))
    # drift at the 1st and the 4th, whose feed-forward (200, 200) is out of range
    f = np.array([[-90.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-200.0, 0.0, 0.0]])
    u = np.array([[140.0, 60.0], [135.0, 45.0], [64.0, -66.9], [140.0, 60.0]])
    ctrl = (G[:, :, 0] * u[:, None, 0] + G[:, :, 1] * u[:, None, 1]) + c  # as the loop sums:
    # (200, 80) but the 3rd, (0.1, 129.9), which fits
    out = actuator_commands(G, u, c, rng, "scale", J, f)[0]
    held = np.einsum("ij,j->i", G[0], np.linalg.pinv(J[0]) @ -f[0]) + c[0]
    np.testing.assert_allclose(out[0], limit_with_drift(ctrl[:1], held[None], rng)[0][0])
    np.testing.assert_allclose(out[1], limit_with_drift(ctrl[1:2], c[1:2], rng)[0][0])
    assert not np.allclose(out[1], limit_controls(ctrl[1:2], rng)[0][0])  # c is kept
    np.testing.assert_array_equal(out[2], ctrl[2])
    np.testing.assert_array_equal(out[3], limit_controls(ctrl[3:], rng)[0][0])
    for s in (slice(1, 2), slice(1, 3), slice(3, 4)):  # bit-identical in any company
        np.testing.assert_array_equal(
            actuator_commands(G[s], u[s], c[s], rng, "scale", J[s], f[s])[0], out[s]
        )
    clipped = actuator_commands(G, u, c, rng, "clip", J, f)[0]
    np.testing.assert_array_equal(clipped[0], [130.0, 80.0])


def test_actuator_commands_are_continuous_in_the_drift():
    """Still water (f = 0) and a current of 1e-15 are limited alike: a still-water point
    was scaled whole, offset and all, and any drift at all switched it to keeping the
    offset (its controls moved by tens of newtons; the vehicles' effort by 10-20%)."""
    rng = np.array([[-65.0, 130.0], [-65.0, 130.0]])
    G = np.array([[[1.0, 1.0], [1.0, -1.0]]])
    c = np.array([[20.0, -10.0]])
    J = np.array([[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]])
    u = np.array([[135.0, 45.0]])  # controls (200, 80)
    still = actuator_commands(G, u, c, rng, "scale", J, np.zeros((1, 3)))[0]
    stirred = actuator_commands(G, u, c, rng, "scale", J, np.array([[1e-15, 1e-15, 0.0]]))[0]
    np.testing.assert_allclose(still, stirred, atol=1e-12)


def test_only_a_current_along_the_target_heading_can_be_cancelled(uv):
    """The drift at the target in the null space of J+ is the current's component across
    the target heading: at 0 and 180 deg none (to rounding), at 90 deg all of it; where it
    is not zero the point cannot converge and says why."""
    d = np.radians([0.0, 45.0, 90.0, 180.0, 250.0])
    x0 = np.c_[np.zeros((5, 3)), np.full(5, 0.3), d]
    for heading in (0.0, 1.0):
        target = np.array([0.0, 0.0, heading])
        across = np.abs(0.3 * np.sin(d - heading))
        np.testing.assert_allclose(uv.null_drift(x0, target), across, atol=1e-15)
    reasons = uv.unreachable(x0, TARGET)
    assert list(reasons == "") == [True, False, False, True, False]
    assert set(reasons[reasons != ""]) == {"drift in the null space at the target"}
    still = np.c_[np.zeros((1, 3)), 0.0, np.pi / 2]
    assert uv.null_drift(still, TARGET)[0] == 0.0 and uv.unreachable(still, TARGET)[0] == ""


def test_a_current_beyond_the_thrust_is_reported_not_a_failure(uv):
    x0 = np.array([[1, 0, 0, 4.0, 0.0], [1, 0, 0, 0.2, 0.0]])
    r = rollout(uv, IKC(K=(1.0, 1.0, 1.0), kK=0.2), x0, TARGET, 2.0, TOL, progress=False)
    assert list(r.records["unreachable"]) == ["current exceeds thrust", ""]
    assert not r.records["converged"][0] and not r.records["diverged"].any()


@pytest.mark.parametrize(
    "params, match",
    [
        ({"current": "whirlpool"}, "current must be one of"),
        ({"drift": "guessed"}, "drift must be one of"),
        ({"current_width": -1.0}, "current_width must be a positive"),
        ({"current_center": [1.0]}, "current_center must be two numbers"),
        ({"current_speed": 1.0}, "unknown parameters current_speed"),
    ],
)
def test_a_bad_current_spec_is_rejected(params, match):
    with pytest.raises(SpecError, match=match):
        UnderwaterVehicle(params=params)


def test_a_bad_current_spec_in_a_file_exits_2(tmp_path):
    from nsa.bench import main

    text = benchmark_files(UnderwaterVehicle)["current"].read_text()
    spec = tmp_path / "bad.toml"
    spec.write_text(text.replace('current = "uniform"', 'current = "tidal"'))
    assert (
        main(
            ["underwater_vehicle", "--benchmark", str(spec), "--grid", "--out", str(tmp_path / "o")]
        )
        == 2
    )
    spec.write_text(text.replace("current_speed = { min = 0.0", "current_speed = { min = -1.0"))
    assert (
        main(
            ["underwater_vehicle", "--benchmark", str(spec), "--grid", "--out", str(tmp_path / "o")]
        )
        == 2
    )


def test_psc_holds_a_smaller_neighbourhood_than_ikc_in_a_cross_current(uv):
    """Across the target heading (the null-space direction) IKC is carried away; the
    seed's NSA with drift turns into the current and stays near the target, over the
    benchmark's horizon."""
    bench = default_benchmark(UnderwaterVehicle)
    ctl = bench.build_controllers()
    x0 = np.array([[2.0, 2.0, np.pi / 2, 0.3, np.pi / 2]])
    h = bench.horizon
    delta = {
        k: rollout(uv, ctl[k], x0, TARGET, h, TOL, progress=False).records["neighbourhood"][0, 0]
        for k in ("ikc", "psc")
    }
    assert delta["psc"] < 0.25 * delta["ikc"]


def test_the_estimated_current_converges_to_the_true_one():
    uv = UnderwaterVehicle(params={"drift": "estimated", "observer_rate": 2.0})
    x0 = np.array([[0, 0, 0, 0.3, 0.0], [0, 0, 0, 0.2, np.pi / 2]])
    batch = _batch(uv, x0)
    assert not uv.observe(batch).f.any()  # unknown at the start
    _steps(uv, batch, 3000)
    np.testing.assert_allclose(uv.observe(batch).f[:, :2], [[0.3, 0.0], [0.0, 0.2]], atol=0.02)


def test_rollouts_are_deterministic(uv):
    x0 = np.array([[2.0, -1.0, 1.0, 0.3, 2.0], [-1.0, 3.0, -2.0, 0.1, 0.5]])
    ctl = default_benchmark(UnderwaterVehicle).build_controllers()["psc"]
    a = rollout(uv, ctl, x0, TARGET, 3.0, TOL, progress=False)
    b = rollout(UnderwaterVehicle(), ctl, x0, TARGET, 3.0, TOL, progress=False)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)


def test_every_benchmark_fits():
    uv = UnderwaterVehicle()
    for path in benchmark_files(UnderwaterVehicle).values():
        bench = load_benchmark(path)
        bench.check(UnderwaterVehicle(params=bench.parameters))
        assert 0.0 in bench.initial_states(uv)[:, 3]  # zero current in every grid


# ---- the vehicle with heave (Example 2), the same hull ------------------------------------
@pytest.fixture(scope="module")
def uh():
    return UnderwaterHeave()


def test_both_vehicles_share_one_hull(uv, uh):
    """The hull, its thruster sites and the water come from the shared includes: the same
    numbers in both compiled models, the heave model adding a slide and a thruster."""
    a, b = uv.model, uh.model
    for name in ("hull", "nose"):
        ga, gb = a.geom(name), b.geom(name)
        np.testing.assert_array_equal(ga.size, gb.size)
    np.testing.assert_array_equal(a.numeric_data, b.numeric_data)
    np.testing.assert_array_equal(a.body("hull").inertia, b.body("hull").inertia)
    assert a.body("hull").mass[0] == b.body("hull").mass[0]
    for name in ("thruster_left", "thruster_right"):
        np.testing.assert_array_equal(a.site(name).pos, b.site(name).pos)
        np.testing.assert_array_equal(a.actuator(name).ctrlrange, b.actuator(name).ctrlrange)
    assert (a.opt.density, a.opt.timestep) == (b.opt.density, b.opt.timestep)
    assert b.nu == a.nu + 1 and b.nv == a.nv + 1


def test_heave_added_mass_and_drag_are_the_published_ones(uh):
    """Axisymmetric: heave as sway. Sinking at 0.3 m/s through still water, the heave
    force over one step is Z_ww w|w|, and the heave thruster is a T200."""
    m = uh.model
    heave = m.joint("heave").dofadr[0]
    assert m.dof_armature[heave] == pytest.approx(ADDED["heave"])
    batch = _batch(uh, np.zeros((1, 6)))
    batch.qvel[:, heave] = -0.3
    uh.before_step(batch)
    batch.step(stage=uh.observe_stage)
    force = (MASS + ADDED["heave"]) * (batch.qvel[0, heave] + 0.3) / uh.dt
    assert force == pytest.approx(-PUBLISHED["Z_ww"] * 0.09, rel=1e-6)
    np.testing.assert_allclose(m.actuator("thruster_heave").ctrlrange, [-28.6, 36.4])


def test_the_heave_vehicle_is_neutrally_buoyant(uh):
    """No thrust, still water: it hovers where it is set (gravcomp cancels the weight);
    without gravcomp it sinks."""
    x0 = np.array([[0.0, 0.0, -1.0, 0.3, 0.0, 0.0]])
    batch = _batch(uh, x0)
    _steps(uh, batch, 500, ctrl=np.zeros(3))
    np.testing.assert_allclose(uh.observe(batch).x, x0[:, :4], atol=1e-9)
    sinking = mujoco.MjModel.from_xml_path(str(uh.model_path()))
    sinking.body_gravcomp[:] = 0.0
    d = mujoco.MjData(sinking)
    for _ in range(100):
        mujoco.mj_step(sinking, d)
    assert d.qpos[sinking.joint("heave").qposadr[0]] < -0.1


def test_heave_J_against_the_simulated_motion(uh):
    """The three loops hold a command u = (surge, heave, yaw rate): the velocity
    approaches J u, heave included (to the sideslip of the turning hull, 0.02 m/s)."""
    rng = np.random.default_rng(2)
    x0 = np.c_[rng.uniform(-2, 2, (4, 3)), rng.uniform(-np.pi, np.pi, 4), np.zeros((4, 2))]
    u = np.c_[rng.uniform(0.2, 0.8, 4), rng.uniform(-0.3, 0.3, 4), rng.uniform(-0.05, 0.05, 4)]
    batch = _batch(uh, x0)
    heave, yaw = uh._v["heave"], uh._v["yaw"]
    for _ in range(400):
        G, c = uh.actuator_map(batch)
        batch.ctrl[:] = limit_controls(
            np.einsum("bij,bj->bi", G, u) + c, uh.model.actuator_ctrlrange
        )[0]
        uh.before_step(batch)
        batch.step(stage=uh.observe_stage)
    obs = uh.observe(batch)
    xdot = np.c_[uh._ground_velocity(batch), batch.qvel[:, heave], batch.qvel[:, yaw]]
    np.testing.assert_allclose(xdot, np.einsum("bij,bj->bi", obs.J, u) + obs.f, atol=0.03)
    assert np.abs(batch.qvel[:, heave]).max() > 0.1  # the heave loop moved it
