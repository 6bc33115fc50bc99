"""The planners' model of the free-floating robots (nsa.systems.momentum_prediction) against
MuJoCo, the tailed robot's (from the momentum twin's tables) and the floating arm's (a
position stage per predicted state), and the planners on it: its limits at every predicted
knot, and following a plan between plans (`replan`)."""

import dataclasses

import numpy as np
import pytest

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.control import NSAMPC, InputLimits
from nsa.control.limits import into_limits
from nsa.control.passive import Passive
from nsa.model_error import prediction_error
from nsa.run.rollout import rollout
from nsa.systems import get_system
from nsa.systems.momentum_twin import placed

ROBOT = get_system("tailed_robot")
GAINS = {"K": (1.0, 1.0, 1.0), "kK": 8.0, "kN": 24.0, "orient_band": 0.1, "orientation": "away"}


def benchmark(name: str, robot=ROBOT):
    bench = load_benchmark(benchmark_path(robot, name))
    return bench, bench.make_system(robot)


def measured(system, x0, spin=None, target=None):
    """What a controller sees at the starts x0 (file units converted) towards `target`
    (default zero), with the base turning at `spin` (B, 3) rad/s, body axes, if given: e,
    J, f, the limits and the batch, placed at the position stage."""
    batch = placed(system, x0)
    if spin is not None:
        root = system.attitude.dof_root
        batch.qvel[:, root + 3 : root + 6] = spin
    obs = system.observe(batch)
    G, c = system.actuator_map(batch)
    ranges = system.control_range(batch)
    limits = InputLimits(G, c, ranges[..., 0], ranges[..., 1], system.range_barrier(batch))
    target = np.zeros(system.n) if target is None else target
    return system.error(target, obs.x), obs.J, obs.f, limits, batch


def test_the_model_starts_at_the_J_and_drift_mujoco_gives():
    """From a jump's take-off (spin about all three axes, the tail at its launch pose or
    turned), the model's J and drift at its start are MuJoCo's momentum map's, to the
    tables' interpolation (1 deg nodes)."""
    bench, system = benchmark("jump")
    x0 = bench.initial_states(system)[::37]
    x0[1::2, 3:5] = np.deg2rad([[40.3, -61.7]])  # off the nodes and the launch pose
    e, J, f, limits, batch = measured(system, x0)
    assert np.abs(f).max() > 0.5  # rad/s: the spin is there to be read
    model = system.prediction(batch, np.zeros(3), 0.001)
    s = model.start(e, f, 1)
    np.testing.assert_allclose(model.state(s), system.observe(batch).x, atol=1e-12)
    np.testing.assert_allclose(model.jacobian(s), J, atol=2e-3 * np.abs(J).max())
    np.testing.assert_allclose(model.drift(s), f, atol=2e-3 * np.abs(f).max())


def test_the_floating_arms_model_starts_at_mujocos_state_J_and_drift():
    """The floating arm, its base spinning: the model's state, J (7 x 6) and drift at its
    start are what the controller observes, to rounding (the probe runs MuJoCo's own
    momentum map at the encoders' joints)."""
    robot = get_system("floating_arm")
    bench, system = benchmark("default", robot)
    x0 = bench.initial_states(system)[::13]
    spin = np.random.default_rng(3).normal(scale=0.05, size=(len(x0), 3))
    e, J, f, limits, batch = measured(system, x0, spin)
    assert np.abs(f[:, :3]).max() > 0.02  # rad/s: the spin is there to be read
    model = system.prediction(batch, np.zeros(system.n), 0.01)
    s = model.start(e, f, 2)
    np.testing.assert_allclose(model.state(s)[::2], system.observe(batch).x, atol=1e-12)
    np.testing.assert_allclose(model.jacobian(s)[1::2], J, atol=1e-9)
    np.testing.assert_allclose(model.drift(s)[1::2], f, atol=1e-9)


@pytest.mark.parametrize(
    "robot, name, horizon, share",
    [
        ("tailed_robot", "flight", 1.0, 0.05),
        ("tailed_robot", "jump", 0.3, 0.05),
        # over 4 s (a plan's order there): the wheels' spin-up, which the model does
        # not see, costs it about half a degree of the turn
        ("floating_arm", "default", 4.0, 0.1),
    ],
)
def test_the_model_follows_the_simulated_attitude(robot, name, horizon, share):
    """A held input on the physics, and on the model from what the controller saw (its
    joints from the encoders, its momentum from the drift): each measure predicted within
    `share` of how far it moved. A J or drift of the wrong sign misses by more than the
    turn."""
    bench, system = benchmark(name, get_system(robot))
    x0 = bench.initial_states(system)[::29][:6]
    error, moved = prediction_error(system, bench, x0, horizon)
    assert (np.median(error, axis=0) < share * np.median(moved, axis=0)).all(), (error, moved)


def test_the_model_tells_when_a_jump_lands():
    """From a jump's take-off, the predicted time to touchdown (the foot's ballistic fall,
    System.time_to_score) is within 25 ms (5% of the flight) of the touchdown the runner
    scores, the tail held (the attitude's turn, which it neglects, moves the foot), and
    the jump is judged there, before its episode ends; released 15 m up (flight), the
    robot lands long after the 1.5 s horizon, and is judged at the horizon instead."""
    bench, system = benchmark("jump")
    x0 = bench.initial_states(system)[::91]
    run = rollout(
        system, Passive(), x0, np.zeros(3), bench.horizon, bench.tolerances(system),
        progress=False,
    )  # fmt: skip
    model = system.prediction(placed(system, x0), np.zeros(3), 0.001, bench.horizon)
    assert run.records["scored"].all()
    np.testing.assert_allclose(model.time_left(), run.records["scored_time"], atol=0.025)
    assert model.judged_at_score(model.time_left()).all()
    bench, system = benchmark("flight")
    x0 = bench.initial_states(system)[:3]
    model = system.prediction(placed(system, x0), np.zeros(3), 0.001, bench.horizon)
    assert (model.time_left() > 1.7).all()
    assert not model.judged_at_score(model.time_left()).any()


def arm_planner(**settings):
    """The floating arm's NSA-MPC (benchmarks/floating_arm/mpc.toml) with `settings`."""
    bench = load_benchmark(benchmark_path(get_system("floating_arm"), "mpc"))
    return dataclasses.replace(bench.build_controllers()["nsa_mpc"], **settings)


@pytest.mark.parametrize("constrain", [True, False])
@pytest.mark.parametrize(
    "robot, name, period, aim_at_stop, make",
    [
        # the tail's pitch (setup column 3) 8 deg from its stop, 25 ms knots
        (
            "tailed_robot", "flight", 0.001, False,
            lambda **s: NSAMPC(**GAINS, plan_horizon=0.2, knots=4, tail=0.2, **s),
        ),
        # the shoulder's yaw (state column 3) 8 deg from its stop, 0.5 s knots
        (
            "floating_arm", "default", 0.01, True,
            lambda **s: arm_planner(plan_horizon=2.0, knots=4, tail=0.5, replan=0.0, **s),
        ),
    ],
)  # fmt: skip
def test_the_plan_keeps_the_joints_ranges_at_every_predicted_step(
    robot, name, period, aim_at_stop, make, constrain
):
    """From starts with a joint 8 deg from its stop and wide samples, the joints the model
    predicts under the plan (each input scaled into the servos' ranges that the stop rule
    narrows at the predicted joints, as the planner runs it) stay within their ranges, and
    every knot is within those ranges where it starts; unconstrained, the plan drives a
    joint past its stop."""
    bench, system = benchmark(name, get_system(robot))
    x0 = bench.initial_states(system)[::25]
    x0[:, 3] = np.deg2rad(82.0)
    # towards a level attitude, which drives the tail (not in the error) to its stop; the
    # arm's joints are in the error: its shoulder's yaw is aimed at its stop
    target = np.zeros(system.n)
    if aim_at_stop:
        target[3] = system.stops.range[0, 1]
    e, J, f, limits, batch = measured(system, x0, target=target)
    planner = make(spread=2.0, constrain=constrain)
    model = system.prediction(batch, target, period)
    plan, _ = planner.plan(e, J, f, limits, model)
    stopped = [list(system.attitude.qpos).index(a) for a in system.stops.qpos]
    lo, hi = system.stops.range.T
    s, outside, past = model.start(e, f, 1), 0.0, 0.0
    for k in range(planner.knots):
        for sub in range(planner.substeps):
            within = model.limits(s, limits)
            u = into_limits(plan[:, None, k], within)[:, 0] if constrain and sub else plan[:, k]
            ctrl = np.einsum("bij,bj->bi", within.G, u) + within.c
            if sub == 0:
                outside = max(outside, (ctrl - within.hi).max(), (within.lo - ctrl).max())
            s = model.advance(s, model.jacobian(s), u, planner.knot_time / planner.substeps)
            q = s.q[:, stopped]
            past = max(past, (q - hi).max(), (lo - q).max())
    if constrain:
        # the Euler steps of the stop rule's exponential approach: within rounding of it
        assert outside <= 0.01 and past <= 1e-3, (outside, past)  # rad/s of 10, rad
    else:
        assert outside > 0.1 and past > np.deg2rad(1.0), (outside, past)


def test_the_arms_plan_depends_on_its_point_alone():
    """The floating arm's plans, made together or one by one (the probe's position stage
    over the batch of every point's samples, or over one point's), bit for bit, and the
    same on rerun: a sweep plans the same chunked or not."""
    bench, system = benchmark("default", get_system("floating_arm"))
    x0 = bench.initial_states(system)[::23]
    planner = arm_planner(plan_horizon=2.0, knots=4, tail=0.5, replan=0.0)

    def plans(starts):
        e, J, f, limits, batch = measured(system, starts)
        return planner.plan(e, J, f, limits, system.prediction(batch, np.zeros(7), 0.01))[0]

    together = plans(x0)
    alone = np.concatenate([plans(x0[i : i + 1]) for i in range(len(x0))])
    np.testing.assert_array_equal(together, alone)
    np.testing.assert_array_equal(plans(x0), together)


def test_between_plans_the_planner_follows_its_plan():
    """With replan = 3 periods, the second and third commands are the plan's first knot
    (still in it), though the error moved; the fourth is planned again."""
    bench, system = benchmark("flight")
    x0 = bench.initial_states(system)[::50]
    e, J, f, limits, batch = measured(system, x0)
    planner = NSAMPC(**GAINS, plan_horizon=0.2, knots=4, tail=0.2, replan=0.003)
    model = system.prediction(batch, np.zeros(3), 0.001)
    first, _ = planner.command(e, J, f, limits, model)
    later = [planner.command(0.9 * e, J, f, limits, model)[0] for _ in range(3)]
    np.testing.assert_array_equal(later[0], first)
    np.testing.assert_array_equal(later[1], first)
    assert not np.array_equal(later[2], first)
    with pytest.raises(ValueError, match="replan"):
        NSAMPC(**GAINS, replan=-0.01)
