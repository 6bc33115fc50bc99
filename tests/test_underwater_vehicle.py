"""The underwater vehicle: the current through MuJoCo's fluid forces, its kinematics, its
thrust limits, the drift-aware limiting, the parameters and determinism."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

from nsa.control import IKC
from nsa.errors import SpecError
from nsa.limits import limit_command, limit_controls, limit_with_drift
from nsa.rollout import rollout
from nsa.spec import benchmark_files, default_benchmark, load_benchmark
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


def test_added_mass_is_the_fluid_models_own(uv):
    """The armatures are rho times MuJoCo's virtual mass and inertia of the hull."""
    m = uv.model
    virtual = m.opt.density * m.geom_fluid[m.geom("hull").id, 6:12]
    np.testing.assert_allclose(m.dof_armature, virtual[[0, 1, 4]], rtol=1e-3)
    assert virtual[0] < 0.05 * virtual[1]  # slender: surge small, sway large


def test_a_passive_hull_drifts_with_the_current(uv):
    """No thrust: the hull is carried along by the medium's velocity and reaches it."""
    x0 = np.array([[0, 0, 0, 0.3, 0.0], [0, 0, 0, 0.3, np.pi / 2], [0, 0, 0, 0.0, 0.0]])
    batch = _batch(uv, x0)
    _steps(uv, batch, 3000)
    v = uv._ground_velocity(batch)
    np.testing.assert_allclose(v[0], [0.3, 0.0], atol=0.02)
    np.testing.assert_allclose(v[1], [0.0, 0.3], atol=0.02)
    np.testing.assert_allclose(v[2], 0.0, atol=1e-9)


def test_the_slides_follow_the_heading(uv):
    """Added mass acts along the hull's axes: before each step the slides (surge, with
    the small added mass; sway, with the large one) turn to the heading, and the pose
    and ground velocity stay what they were."""
    x0 = np.array([[1.0, -2.0, 0.3, 0.3, 2.0], [0.5, 0.5, -2.0, 0.2, 0.0]])
    batch = _batch(uv, x0)
    _steps(uv, batch, 50, ctrl=np.array([80.0, 20.0]))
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
    uv.before_step(batch)  # the medium's velocity follows the vehicle's position
    np.testing.assert_allclose(batch.expanded("opt.wind")[:, :2], vortex, atol=1e-9)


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
    assert uv.top_speed == pytest.approx(1.97, abs=0.05)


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


def test_limit_command_limits_each_point_by_its_own_feed_forward():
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
    ctrl = np.array([[200.0, 80.0], [200.0, 80.0], [0.1, 129.9], [200.0, 80.0]])  # 3rd fits
    out = limit_command(ctrl, rng, "scale", G, c, J, f)
    held = np.einsum("ij,j->i", G[0], np.linalg.pinv(J[0]) @ -f[0]) + c[0]
    np.testing.assert_allclose(out[0], limit_with_drift(ctrl[:1], held[None], rng)[0][0])
    np.testing.assert_allclose(out[1], limit_with_drift(ctrl[1:2], c[1:2], rng)[0][0])
    assert not np.allclose(out[1], limit_controls(ctrl[1:2], rng)[0][0])  # c is kept
    np.testing.assert_array_equal(out[2], ctrl[2])
    np.testing.assert_array_equal(out[3], limit_controls(ctrl[3:], rng)[0][0])
    for s in (slice(1, 2), slice(1, 3), slice(3, 4)):  # bit-identical in any company
        np.testing.assert_array_equal(
            limit_command(ctrl[s], rng, "scale", G[s], c[s], J[s], f[s]), out[s]
        )
    np.testing.assert_array_equal(limit_command(ctrl, rng, "clip", G, c, J, f)[0], [130.0, 80.0])


def test_limit_command_is_continuous_in_the_drift():
    """Still water (f = 0) and a current of 1e-15 are limited alike: a still-water point
    was scaled whole, offset and all, and any drift at all switched it to keeping the
    offset (its controls moved by tens of newtons; the vehicles' effort by 10-20%)."""
    rng = np.array([[-65.0, 130.0], [-65.0, 130.0]])
    G = np.array([[[1.0, 1.0], [1.0, -1.0]]])
    c = np.array([[20.0, -10.0]])
    J = np.array([[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]])
    ctrl = np.array([[200.0, 80.0]])
    still = limit_command(ctrl, rng, "scale", G, c, J, np.zeros((1, 3)))
    stirred = limit_command(ctrl, rng, "scale", G, c, J, np.array([[1e-15, 1e-15, 0.0]]))
    np.testing.assert_allclose(still, stirred, atol=1e-12)


def test_a_current_beyond_the_thrust_is_reported_not_a_failure(uv):
    x0 = np.array([[1, 0, 0, 2.5, 0.0], [1, 0, 0, 0.2, 0.0]])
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
        main(["underwater_vehicle", "--spec", str(spec), "--grid", "--out", str(tmp_path / "o")])
        == 2
    )
    spec.write_text(text.replace("current_speed = { min = 0.0", "current_speed = { min = -1.0"))
    assert (
        main(["underwater_vehicle", "--spec", str(spec), "--grid", "--out", str(tmp_path / "o")])
        == 2
    )


def test_psc_holds_a_smaller_neighbourhood_than_ikc_in_a_cross_current(uv):
    """Across the target heading (the null-space direction) IKC is carried away; the
    seed's NSA with drift turns into the current and stays near the target."""
    bench = default_benchmark(UnderwaterVehicle)
    ctl = bench.build_controllers()
    x0 = np.array([[2.0, 2.0, np.pi / 2, 0.3, np.pi / 2]])
    delta = {
        k: rollout(uv, ctl[k], x0, TARGET, 40.0, TOL, progress=False).records["neighbourhood"][0, 0]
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
        np.testing.assert_array_equal(a.geom_fluid[ga.id], b.geom_fluid[gb.id])
    assert a.body("hull").mass[0] == b.body("hull").mass[0]
    for name in ("thruster_left", "thruster_right"):
        np.testing.assert_array_equal(a.site(name).pos, b.site(name).pos)
        np.testing.assert_array_equal(a.actuator(name).ctrlrange, b.actuator(name).ctrlrange)
    assert (a.opt.density, a.opt.timestep) == (b.opt.density, b.opt.timestep)
    assert b.nu == a.nu + 1 and b.nv == a.nv + 1


def test_heave_added_mass_is_the_fluid_models_own(uh):
    m = uh.model
    virtual = m.opt.density * m.geom_fluid[m.geom("hull").id, 6:12]
    heave = m.joint("heave").dofadr[0]
    np.testing.assert_allclose(m.dof_armature[heave], virtual[2], rtol=1e-3)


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
    approaches J u, heave included."""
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
    np.testing.assert_allclose(xdot, np.einsum("bij,bj->bi", obs.J, u) + obs.f, atol=0.02)
    assert np.abs(batch.qvel[:, heave]).max() > 0.1  # the heave loop moved it
