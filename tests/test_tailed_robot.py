"""The tailed robot as a benchmark system: J and f against MuJoCo, the SO(3) error, the
tail's range kept by the commands, touchdown scoring, and bad input refused in one line."""

import mujoco
import mujoco.batch
import numpy as np
import pytest
from conftest import run_bench

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.control import NSA, Passive
from nsa.control.limits import limit_controls
from nsa.run.metrics import Tracker
from nsa.run.rollout import rollout
from nsa.systems import OneData, get_system, so3
from nsa.systems.base import System
from nsa.systems.stops import RANGE_MARGIN, barrier_slope

POS = mujoco.mjtStage.mjSTAGE_POS


@pytest.fixture(scope="module")
def robot():
    return get_system("tailed_robot")()


def flight_starts(robot, rows):
    """Initial conditions in file units (attitude, tail pitch, yaw, spin) high in the air."""
    rows = np.atleast_2d(rows)
    x = np.zeros((len(rows), 11))
    x[:, :5] = rows[:, :5]
    x[:, 6] = 15.0  # height: no floor within the runs
    x[:, 8:11] = rows[:, 5:8] if rows.shape[1] > 5 else 0.0
    return robot.to_internal(x)


def flight_records(robot, controller, x0) -> dict:
    """The per-point records of `controller` from x0 under the flight benchmark's target,
    horizon and tolerances."""
    bench = load_benchmark(benchmark_path(robot, "flight"))
    return rollout(
        robot,
        controller,
        x0,
        bench.target_state(robot),
        bench.horizon,
        bench.tolerances(robot),
        nthread=1,
        progress=False,
    ).records


def placed(robot, x0):
    batch = mujoco.batch.Batch(robot.model, len(x0), nthread=1)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    robot.set_state(batch, x0)
    batch.forward()
    return batch


def test_J_equals_the_map_from_mj_angmomMat(robot):
    rng = np.random.default_rng(3)
    rows = np.column_stack(
        [rng.uniform(-70, 70, (6, 3)), rng.uniform(-85, 85, (6, 2)), rng.uniform(-100, 100, (6, 3))]
    )
    x0 = flight_starts(robot, rows)
    obs = robot.observe(placed(robot, x0))
    m = robot.model
    root = m.joint("root").dofadr[0]
    tail = [m.joint(j).dofadr[0] for j in ("tail_pitch", "tail_yaw")]
    for i, x in enumerate(x0):
        d = mujoco.MjData(m)
        robot.set_state(OneData(d), x[None])
        mujoco.mj_forward(m, d)
        A = np.zeros((3, m.nv))
        mujoco.mj_angmomMat(m, d, A, m.body("body").id)
        A_w = A[:, root + 3 : root + 6]
        Jb = -np.linalg.solve(A_w, A[:, tail])
        Jri = so3.right_jacobian_inv(obs.x[i])
        np.testing.assert_allclose(obs.J[i], Jri @ Jb, atol=1e-9)
        # the drift: the body rate the tail does not make, from the momentum L
        L = A @ d.qvel
        w_drift = np.linalg.solve(A_w, L - A[:, tail] @ d.qvel[tail])
        np.testing.assert_allclose(obs.f[i], Jri @ w_drift, atol=1e-9)


@pytest.mark.parametrize("spin", [0.0, 90.0])
def test_J_and_f_predict_the_simulated_attitude(robot, spin):
    """Tail rates held constant: integrating xdot = f + J qdot_tail follows the simulation."""
    rows = [
        [20, -30, 40, 10, -20, spin, -spin / 2, spin / 3],
        [-50, 10, 5, -40, 30, -spin, 0.0, spin],
    ]
    x0 = flight_starts(robot, rows)
    batch = placed(robot, x0)
    batch.ctrl[:] = [[3.0, -2.0], [-2.5, 4.0]]
    m = robot.model
    tail = [m.joint(j).dofadr[0] for j in ("tail_pitch", "tail_yaw")]
    obs = robot.observe(batch)
    x = obs.x.copy()
    for _ in range(200):  # 0.2 s, the tail moving by about 0.5 rad
        qdot = batch.qvel[:, tail].copy()
        before = robot.observe(batch)
        batch.step(stage=POS)
        after = robot.observe(batch)
        xdot_a = before.f + np.einsum("bij,bj->bi", before.J, qdot)
        xdot_b = after.f + np.einsum("bij,bj->bi", after.J, batch.qvel[:, tail])
        x = x + 0.5 * (xdot_a + xdot_b) * robot.dt  # trapezoid
    moved = np.rad2deg(np.linalg.norm(after.x - obs.x, axis=1))
    assert (moved > 5).all()  # the attitude did change a lot
    err = np.rad2deg(np.linalg.norm(so3.error(after.x, x), axis=1))
    assert (err < 0.05).all(), err


def test_so3_error_properties(robot):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3))
    x *= (rng.uniform(0, np.pi * 0.99, 50) / np.linalg.norm(x, axis=1))[:, None]
    target = rng.normal(size=(50, 3)) * 0.8
    np.testing.assert_allclose(robot.error(x, x), 0.0, atol=1e-12)  # zero at the target
    # |e| is the angle between the attitudes: from the trace of R^T R_d
    R, Rd = so3.quat_to_mat(so3.rotvec_to_quat(x)), so3.quat_to_mat(so3.rotvec_to_quat(target))
    cos = (np.einsum("bji,bji->b", R, Rd) - 1) / 2
    np.testing.assert_allclose(
        np.linalg.norm(robot.error(target, x), axis=1), np.arccos(np.clip(cos, -1, 1)), atol=1e-7
    )
    # e is the rotation (body axes) from x to the target: R(x) exp(e) = R(target)
    Re = so3.quat_to_mat(so3.rotvec_to_quat(robot.error(target, x)))
    np.testing.assert_allclose(R @ Re, Rd, atol=1e-9)
    # at a level target e = -x: the coordinates' difference
    np.testing.assert_allclose(robot.error(np.zeros(3), x), -x, atol=1e-12)
    # continuous where per-component differences jump: 170 deg and -170 deg about z are
    # 20 deg apart
    e = robot.error(np.deg2rad([0, 0, 170.0]), np.deg2rad([[0, 0, -170.0]]))
    np.testing.assert_allclose(np.rad2deg(np.linalg.norm(e)), 20.0, atol=1e-9)
    # small changes of x give small changes of e
    dx = 1e-6 * rng.normal(size=x.shape)
    de = robot.error(target, x + dx) - robot.error(target, x)
    assert np.abs(de).max() < 1e-4


def test_right_jacobian_inverse_is_the_rate_map():
    rng = np.random.default_rng(1)
    phi = rng.normal(size=(20, 3))
    phi *= (rng.uniform(1e-6, 3.0, 20) / np.linalg.norm(phi, axis=1))[:, None]
    w = rng.normal(size=(20, 3))
    h = 1e-6  # R(t + h) = R exp(h w): the rotation vector moves by J_r^-1 w h
    q = so3.quat_mul(so3.rotvec_to_quat(phi), so3.rotvec_to_quat(h * w))
    rate = (so3.quat_to_rotvec(q) - phi) / h
    np.testing.assert_allclose(
        rate, np.einsum("bij,bj->bi", so3.right_jacobian_inv(phi), w), atol=1e-4
    )


def test_the_jump_starts_as_the_crouch_takes_off(robot):
    """jump.toml starts at take-off: released from the keyframe "crouch", the leg lifts the
    foot off the floor at the benchmark's climbing speed (to 2%), with the tail still at
    its launch pose, and the flight that follows lasts 0.4 to 0.8 s."""
    bench = load_benchmark(benchmark_path(robot, "jump"))
    start = dict(zip(robot.initial_names, bench.grid.points(robot.initial_names)[0]))
    model = robot.model
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("crouch").id)
    mujoco.mj_forward(model, data)
    pushed = False
    while not (pushed and data.ncon == 0):  # the stance, to the foot's lift-off
        mujoco.mj_step(model, data)
        pushed |= data.ncon > 0
        assert data.time < 0.1
    mujoco.mj_subtreeVel(model, data)
    climb = data.subtree_linvel[model.body("body").id, 2]
    np.testing.assert_allclose(climb, start["climb"], rtol=0.02)
    np.testing.assert_allclose(
        np.rad2deg(data.qpos[robot.stops.qpos]), [start["tail_pitch"], start["tail_yaw"]], atol=0.5
    )
    flight = 2 * climb / np.linalg.norm(model.opt.gravity)
    assert 0.4 < flight < 0.8


def test_a_landing_on_the_tail_fails_whatever_the_attitude(robot):
    """Dropped level with the tail hanging straight down (pitch -90 deg: its tip 5 cm below
    the foot), the robot touches down on its tail: scored there, within the attitude's
    tolerance, and not converged; with the tail straight back it lands on its foot."""
    x0 = np.zeros((2, 11))
    x0[0, 3] = -90.0
    x0[:, 6] = 0.2  # the foot 0.2 m up
    records = rollout(
        robot,
        Passive(),  # the tail held as it is
        robot.to_internal(x0),
        np.zeros(3),
        0.5,
        np.array([5.0]),
        nthread=1,
        progress=False,
    ).records
    assert records["scored"].all() and (records["final_error"][:, 0] < 5.0).all()
    assert list(records["scored_failure"]) == ["the tail touched the floor at touchdown", ""]
    assert list(records["converged"]) == [False, True]


def test_joint_ranges_are_kept_by_the_commands(robot):
    """Starts that drive the tail against a stop (a yaw error with the tail at 45, 45 pitches
    it up to 90 deg): the tail slows to rest short of the stops, never at one."""
    x0 = flight_starts(robot, [[0, 0, 30, 45, 45], [0, 0, -60, 80, -80], [60, 0, 0, -80, 0]])
    q_seen = []

    def observer(k, batch, diverged):
        q_seen.append(batch.qpos[:, [-2, -1]].copy())

    r = rollout(
        robot,
        NSA(K=(1, 1, 1), kK=8.0),
        x0,
        np.zeros(3),
        0.8,
        np.array([2.0]),
        nthread=1,
        progress=False,
        observer=observer,
    )
    q = np.array(q_seen)
    lo, hi = robot.tail_range[:, 0], robot.tail_range[:, 1]
    assert (q > lo).all() and (q < hi).all()
    assert np.rad2deg(np.abs(q).max()) > 85  # it did go near a stop
    np.testing.assert_array_equal(r.records["at_stop"], 0.0)


def braking_model(robot, held):
    """The robot's model without gravity; `held`: its body 1e4 times heavier, so a tail
    joint sees its inertia with the rest of the robot held, the most it can see."""
    model = robot.model.__copy__()
    model.opt.gravity[:] = 0.0
    if held:
        body = model.body("body").id
        model.body_mass[body] *= 1e4
        model.body_inertia[body] *= 1e4
    return model


def sweep_into_the_stop(robot, joint, held, command):
    """A tail joint started at rest 1 deg inside its low stop and driven by `command`
    (rad/s, limited each step into control_range) towards its high stop, high in the air
    without gravity; `held`: the body 1e4 times heavier, so the joint sees the inertia with
    the rest of the robot held, the most it can see (the stop rule's). Its distance to the
    stop (rad) and speed (rad/s) at every step."""
    model = braking_model(robot, held)
    data = mujoco.MjData(model)
    x0 = flight_starts(robot, [0, 0, 0, 0, 0])
    x0[0, 3 + joint] = robot.tail_range[joint, 0] + np.deg2rad(1.0)
    robot.set_state(OneData(data), x0)
    mujoco.mj_forward(model, data)
    qpos, dof = robot.stops.qpos[joint], model.jnt_dofadr[model.actuator_trnid[joint, 0]]
    distance, speed = [], []
    for _ in range(600):
        ranges = robot.control_range(OneData(data))[0]
        u = np.zeros(2)
        u[joint] = command
        data.ctrl[:] = np.clip(u, ranges[:, 0], ranges[:, 1])
        mujoco.mj_step(model, data)
        distance.append(robot.tail_range[joint, 1] - data.qpos[qpos])
        speed.append(data.qvel[dof])
    return np.array(distance), np.array(speed)


@pytest.mark.parametrize("held", [False, True], ids=["in flight", "body held"])
@pytest.mark.parametrize("joint", [0, 1], ids=["pitch", "yaw"])
def test_a_tail_at_full_speed_brakes_to_rest_at_the_edge_of_its_stop(robot, joint, held):
    """The stop rule is the servo's braking distance, d(v) = v T + v^2 / (2 a)
    (nsa.systems.stops): driven at full speed across its range, the tail runs at full speed
    until d(10 rad/s) from the stop, then comes to rest within 0.5 deg of it and never on it."""
    stops = robot.stops
    top = robot.model.actuator_ctrlrange[joint, 1]
    brake = top * stops.reaction[joint] + top**2 / (2 * stops.brake[joint])
    np.testing.assert_allclose(stops.stopping_speed(np.array([brake, brake]))[joint], top)
    distance, speed = sweep_into_the_stop(robot, joint, held, top)
    assert (distance > 0).all(), np.rad2deg(distance.min())
    assert np.rad2deg(distance[-1]) < 0.5
    at_speed = np.arange(len(speed)) >= np.argmax(speed > 0.97 * top)
    cruising = at_speed & (distance > brake + np.deg2rad(1.0))
    assert cruising.any() and (speed[cruising] > 0.97 * top).all()


@pytest.mark.parametrize("held", [False, True], ids=["in flight", "body held"])
def test_the_stop_rule_allows_no_more_than_the_servo_brakes(robot, held):
    """Measured braking: the pitch servo commanded to stop from full speed comes to rest
    within the rule's braking distance d(10 rad/s), which assumes its stall torque on the
    joint's locked inertia after a reaction time: in flight, and with the body held."""
    stops = robot.stops
    top = robot.model.actuator_ctrlrange[0, 1]
    brake = top * stops.reaction[0] + top**2 / (2 * stops.brake[0])
    distance, speed = sweep_into_the_stop(robot, 0, held, top)
    at_top = int(np.argmax(speed > 0.99 * top))  # then commanded to stop
    model = braking_model(robot, held)
    data = mujoco.MjData(model)
    x0 = flight_starts(robot, [0, 0, 0, -89, 0])
    robot.set_state(OneData(data), x0)
    data.qvel[model.jnt_dofadr[model.actuator_trnid[0, 0]]] = speed[at_top]
    start = data.qpos[robot.stops.qpos[0]]
    for _ in range(300):
        mujoco.mj_step(model, data)
    travelled = data.qpos[robot.stops.qpos[0]] - start
    assert 0 < travelled < brake, (np.rad2deg(travelled), np.rad2deg(brake))


def test_at_stop_counts_a_tail_at_its_stop(robot):
    x0 = flight_starts(robot, [[0, 0, 0, 90, 0], [0, 0, 0, 0, 0]])
    batch = placed(robot, x0)
    np.testing.assert_array_equal(robot.at_stop(batch), [True, False])


def test_per_simulation_ranges_limit_each_simulation():
    ctrl = np.array([[4.0, 2.0], [4.0, 2.0]])
    ranges = np.array([[[-10, 10], [-10, 10]], [[-10, 1.0], [-10, 10]]])
    out, changed = limit_controls(ctrl, ranges)
    np.testing.assert_allclose(out, [[4.0, 2.0], [1.0, 0.5]])  # scaled as a whole
    np.testing.assert_array_equal(changed, [False, True])


def test_a_jump_is_scored_at_touchdown_and_frozen(robot):
    """The run stops at the first contact while falling; its final error is the one then."""
    bench = load_benchmark(benchmark_path(robot, "jump")).with_overrides(size=2)
    x0 = bench.initial_states(robot)[:3]
    seen = []

    def observer(k, batch, diverged):
        seen.append(
            (
                robot.scored(batch).copy(),
                batch.qpos.copy(),
                robot.measure(robot.error(np.zeros(3), robot.observe(batch).x)),
            )
        )

    ctrl = bench.build_controllers()["nsa"]
    r = rollout(
        robot,
        ctrl,
        x0,
        np.zeros(3),
        bench.horizon,
        bench.tolerances(robot),
        nthread=1,
        progress=False,
        observer=observer,
    )
    rec = r.records
    assert rec["scored"].all() and not rec["diverged"].any()
    hits = np.array([s for s, _, _ in seen])
    first = hits.argmax(axis=0)
    assert hits.any(axis=0).all()
    np.testing.assert_allclose(rec["scored_time"], first * robot.dt)
    assert (rec["scored_time"] > 0.3).all()  # in the air for a while first
    for i, k in enumerate(first):
        np.testing.assert_allclose(rec["final_error"][i], seen[k][2][i])
        np.testing.assert_array_equal(seen[-1][1][i], seen[k][1][i])  # not stepped since
    tol = bench.tolerances(robot)[0]
    np.testing.assert_array_equal(rec["converged"], rec["final_error"][:, 0] < tol)


def test_a_scored_point_is_judged_at_its_scoring():
    """Scored at step 2 (then frozen): inside there -> converged, from its first inside
    step; outside there -> not, though it was inside before. Fractions over its steps."""
    t = Tracker(2, np.array([1.0]), 0.1)
    for k, m in enumerate([[2.0, 2.0], [0.5, 0.5], [0.5, 2.0], [0.5, 2.0], [0.5, 2.0]]):
        t.observe(k, np.array(m)[:, None])
        if k < 4:
            active = np.array([k < 2, k < 2])
            t.actuate(active, np.ones((2, 1)), np.ones((2, 1)), ~active)
    rec = t.records(np.array([[0.5], [2.0]]), np.zeros(2, bool), np.array([2, 2]))
    assert rec["converged"].tolist() == [True, False]
    np.testing.assert_allclose(rec["time_to_converge"], [0.1, np.nan])
    np.testing.assert_allclose(rec["saturation"], [1.0, 1.0])  # 2 of its 2 stepped steps
    np.testing.assert_allclose(rec["scored_time"], [0.2, 0.2])


def test_default_hooks_change_nothing():
    uni = get_system("unicycle")()
    d = mujoco.MjData(uni.model)
    assert System.scored(uni, OneData(d)) is None and System.at_stop(uni, OneData(d)) is None
    r = np.asarray(uni.control_range(OneData(d)))
    np.testing.assert_array_equal(r[0], uni.model.actuator_ctrlrange)


def run_cli(*args):
    return run_bench("tailed_robot", *args)


@pytest.mark.parametrize(
    "args, says",
    [
        (["--benchmark", "nope", "--grid"], "no benchmark 'nope'"),
        (["--grid", "--size", "2", "--axis", "rx=0:190:2"], "orientation angle below 180"),
        (["--grid", "--size", "2", "--axis", "tail_pitch=0:100:2"], "tail_pitch within"),
        (["--grid", "--size", "2", "--axis", "tail_yaw=-95:0:2"], "tail_yaw within"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, says, tmp_path):
    p = run_cli(*args, "--out", str(tmp_path / "out"), "--quiet")
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], p.stderr


def test_nsa_orientation_away_is_the_mirrored_avoidance_term():
    rng = np.random.default_rng(0)
    J, e = rng.normal(size=(50, 3, 2)), rng.normal(size=(50, 3))
    f = np.zeros((50, 3))
    ikc = NSA(K=(1.0, 1.0, 1.0), kK=2.0, kN=1e-12).command(e, J, f)  # kN must be > 0
    towards = NSA(K=(1.0, 1.0, 1.0), kK=2.0, kN=6.0).command(e, J, f)
    away = NSA(K=(1.0, 1.0, 1.0), kK=2.0, kN=6.0, orientation="away").command(e, J, f)
    np.testing.assert_allclose(away - ikc, -(towards - ikc), atol=1e-9)
    with pytest.raises(ValueError, match="orientation"):
        NSA(K=(1.0, 1.0, 1.0), orientation="sideways")


def test_in_flight_nsa_levels_the_body_only_with_t_oriented_away(robot):
    """The null direction t is near the tail's axis: oriented away from lambda the NSA term
    swings the tail off the error axis (docs/method.md, "The tailed robot"); towards it, on
    to it. A pure 60 deg roll with the tail straight back, a 60 deg yaw with the tail at
    (45, -45) deg, and a start of the flight grid: away converges from all three within the
    benchmark's 1.5 s, towards from none."""
    x0 = flight_starts(robot, [[60, 0, 0, 0, 0], [0, 0, 60, 45, -45], [24, 14, -1, -30, 0]])
    done = {
        orientation: flight_records(
            robot, NSA(K=(1.0, 1.0, 1.0), kK=8.0, kN=48.0, orientation=orientation), x0
        )["converged"]
        for orientation in ("towards", "away")
    }
    assert done["away"].all() and not done["towards"].any()


def test_range_barrier_slope_is_the_derivative_of_the_barrier():
    """w(z) = (|z| - a)^2 / (1 - |z|) beyond the margin a, 0 inside: the slope the
    controllers use is its derivative, zero inside, odd, growing towards the stops."""
    a = RANGE_MARGIN
    z = np.linspace(-0.99, 0.99, 2001)
    w = np.where(np.abs(z) > a, (np.abs(z) - a) ** 2 / (1 - np.abs(z)), 0.0)
    np.testing.assert_allclose(
        barrier_slope(z)[1:-1], np.gradient(w, z)[1:-1], rtol=2e-2, atol=1e-3
    )
    assert (barrier_slope(np.linspace(-a, a, 11)) == 0).all()
    outer = np.linspace(a + 0.01, 0.99, 50)
    assert (np.diff(barrier_slope(outer)) > 0).all()
    np.testing.assert_array_equal(barrier_slope(-outer), -barrier_slope(outer))


def test_range_slide_frees_a_tail_held_at_its_stop(robot):
    """A start whose direct descent runs the tail into its pitch stop with 24 deg of error
    left (lambda in range(J): no null-space trap): NSA's slide along V's level set, away
    from the stop, reaches the target within the flight's 1.5 s; without it NSA does not."""
    x0 = flight_starts(robot, [[36.7, 12.3, 20.3, 44.8, 18.4]])
    done = {
        gain: flight_records(
            robot,
            NSA(K=(1.0, 1.0, 1.0), kK=8.0, kN=48.0, orientation="away", range_gain=gain),
            x0,
        )
        for gain in (0.0, 0.1)
    }
    assert done[0.1]["converged"].all() and not done[0.0]["converged"].any()
    assert (done[0.1]["at_stop"] == 0).all()


def test_a_benchmarks_joint_ranges_are_the_ranges_its_stops_keep():
    """flight_free_tail.toml moves the tail's stops to +-1000 deg before the robot reads
    them: 5 deg short of +90 deg, the stock robot's command towards the stop is narrowed
    (the stop rule), the free tail's is not; both name the model file they came from."""
    cls = get_system("tailed_robot")
    stock = load_benchmark(benchmark_path(cls, "flight")).make_system(cls)
    free = load_benchmark(benchmark_path(cls, "flight_free_tail")).make_system(cls)
    np.testing.assert_allclose(np.rad2deg(free.tail_range), [[-1000.0, 1000.0]] * 2)
    np.testing.assert_allclose(np.rad2deg(stock.tail_range), [[-90.0, 90.0]] * 2)
    assert free.source == stock.source == cls.model_path()
    top = []
    for system in (stock, free):
        data = mujoco.MjData(system.model)
        system.set_state(OneData(data), flight_starts(system, [0, 0, 0, 85, 0]))
        mujoco.mj_forward(system.model, data)
        top.append(system.control_range(OneData(data))[0, system.stops.actuators[0], 1])
    full = stock.model.actuator_ctrlrange[stock.stops.actuators[0], 1]
    assert top[0] < 0.5 * full and top[1] == full
