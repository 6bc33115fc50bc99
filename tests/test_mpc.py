"""The planning controllers (nsa.control.mpc) on the kinematic unicycle and its model."""

import numpy as np
import pytest

from nsa.benchmark import benchmark_path, default_benchmark, load_benchmark
from nsa.control import IKC, MPC, NSA, NSAMPC, InputLimits, controller_class
from nsa.control.limits import into_limits
from nsa.control.mpc import lm_steps, plan_cost, plan_residuals, weighted_v
from nsa.core.errors import ControllerError
from nsa.core.linalg import bmv, null_direction
from nsa.model_error import prediction_error
from nsa.run.kinematic import simulate
from nsa.systems import Unicycle, get_system

UNICYCLE = Unicycle()
TARGET = np.zeros(3)
GAINS = {"K": (1.0, 1.0, 1.0), "kK": 0.35}
NSA_GAINS = {**GAINS, "kN": 2.1, "orient_band": 0.1}
RNG = np.random.default_rng(3)


def wheel_limits(x: np.ndarray, bound: float = 10.0) -> InputLimits:
    """The unicycle's wheel-speed box, |wheel| <= bound rad/s, at the states x (B, 3)."""
    B = len(x)
    G = np.broadcast_to(UNICYCLE.input_map, (B, *UNICYCLE.input_map.shape))
    return InputLimits(G, np.zeros((B, 2)), np.full((B, 2), -bound), np.full((B, 2), bound))


def plan_inputs(controller, x, limited=True):
    """The controller's command at the states x on the unicycle's own model, within its
    wheel limits or without any."""
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    model = UNICYCLE.prediction(None, TARGET, 0.02)
    limits = wheel_limits(x) if limited else None
    return controller.command(e, J, np.zeros_like(e), limits, model)


def random_states(B: int) -> np.ndarray:
    return np.column_stack([RNG.uniform(-2, 2, (B, 2)), RNG.uniform(-np.pi, np.pi, B)])


def test_the_weighted_value_weighs_the_null_part_of_lambda():
    e = RNG.normal(size=(50, 3))
    J = UNICYCLE.jacobian(random_states(50))
    t = null_direction.batch(J)
    null = np.einsum("bi,bi->b", t, e) ** 2
    np.testing.assert_allclose(weighted_v.batch(e, J, np.ones(3), 0.0), 0.5 * (e**2).sum(-1))
    np.testing.assert_allclose(
        weighted_v.batch(e, J, np.ones(3), 3.0), 0.5 * ((e**2).sum(-1) + 3.0 * null)
    )


def test_a_plan_scored_early_costs_what_the_plan_cut_there_costs():
    """The cost up to knot `end` (a run scored then: a jump's touchdown) is the cost of the
    plan cut at that knot, its error there the terminal one. Where the run is scored
    there, no term carries the null weight: the plan sees the rest of the run. Where it is
    judged there too (scored before its episode ends), the error there is all it counts."""
    E, Js, U = RNG.normal(size=(9, 3)), RNG.normal(size=(9, 3, 2)), RNG.normal(size=(8, 2))
    weights, K = np.array([0.1, 1.0, 2.0, 0.5, 3.0]), np.ones(3)
    for end in (1, 4, 8):
        cut = plan_cost.batch(E[: end + 1], Js[: end + 1], U[:end], K, weights, end, 0.0, 0.0)
        np.testing.assert_allclose(plan_cost.batch(E, Js, U, K, weights, end, 0.0, 0.0), cut)
    whole = plan_cost.batch(E, Js, U, K, weights, 8.0, 0.0, 0.0)
    assert plan_cost.batch(E, Js, U, K, weights, 4.0, 0.0, 0.0) != whole
    # scored at the end: the cost of the same plan with no null weight anywhere
    no_null = np.array([*weights[:4], 0.0])
    scored = plan_cost.batch(E, Js, U, K, weights, 4.0, 1.0, 0.0)
    np.testing.assert_array_equal(scored, plan_cost.batch(E, Js, U, K, no_null, 4.0, 0.0, 0.0))
    assert scored < plan_cost.batch(E, Js, U, K, weights, 4.0, 0.0, 0.0)
    # judged there: the terminal term (and the effort) alone, whatever the running weight
    terminal = np.array([*weights[:1], 0.0, *weights[2:4], 0.0])
    judged = plan_cost.batch(E, Js, U, K, weights, 4.0, 1.0, 1.0)
    np.testing.assert_array_equal(judged, plan_cost.batch(E, Js, U, K, terminal, 4.0, 0.0, 0.0))
    effort = 0.5 * 0.1 * 0.5 * (U[:4] ** 2).sum()
    np.testing.assert_allclose(judged, 2.0 * 0.5 * (E[4] ** 2).sum() + effort, rtol=1e-12)


@pytest.mark.parametrize("constrain", [True, False])
def test_every_knot_of_the_plan_respects_the_limits_when_constrained(constrain):
    x = random_states(40)
    controller = NSAMPC(**NSA_GAINS, spread=2.0, constrain=constrain)
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    limits = wheel_limits(x, bound=2.0)
    model = UNICYCLE.prediction(None, TARGET, 0.02)
    plan, _ = controller.plan(e, J, np.zeros_like(e), limits, model)
    wheels = np.einsum("ij,bkj->bki", UNICYCLE.input_map, plan)
    inside = np.abs(wheels) <= 2.0 * (1 + 1e-12)
    if constrain:
        assert inside.all()
    else:  # the test can fail: unconstrained plans leave the box
        assert not inside.all()


def test_a_one_knot_plan_on_v_alone_keeps_nsas_direction():
    """With one knot and the cost V at its end, V does not change along NSA's avoidance
    term to first order (it is orthogonal to lambda), so the plan keeps NSA's command
    direction; plain MPC's, planned from IKC, is not it."""
    x = np.array([[0.0, 1.0, 0.3], [0.5, -1.2, -0.2], [-1.0, 0.4, 0.1]])  # near the trap
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    nsa = NSA(**NSA_GAINS).command(e, J, np.zeros_like(e))
    settings = dict(knots=1, plan_horizon=0.01, running=0.0, effort=0.0, spread=0.01)
    planned = plan_inputs(NSAMPC(**NSA_GAINS, avoid=0.0, **settings), x, limited=False)[0]
    plain = plan_inputs(MPC(**GAINS, **settings), x, limited=False)[0]

    def cosine(a, b):
        return np.einsum("bi,bi->b", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)

    assert (cosine(planned, nsa) > 0.999).all()
    assert (cosine(plain, nsa) < 0.9).all()


def test_the_plan_leaves_a_start_that_traps_ikc():
    """On the null line of J+ (the position error sideways, the heading at the target's),
    IKC's command is zero; NSA-MPC leaves the line and brings V down."""
    x0 = np.array([[0.0, 1.0, 0.0]])
    model = UNICYCLE.prediction(None, TARGET, 0.02)
    controller = NSAMPC(**NSA_GAINS)

    def command(e, J, f):
        x = TARGET - e
        return controller.command(e, J, f, wheel_limits(x), model)[0]

    trapped = simulate(UNICYCLE, IKC(**GAINS).command, x0, TARGET, 3.0, dt=0.02)
    left = simulate(UNICYCLE, command, x0, TARGET, 3.0, dt=0.02)
    np.testing.assert_allclose(trapped, x0, atol=1e-12)
    e = UNICYCLE.error(TARGET, left)[0]
    assert np.linalg.norm(e[:2]) < 0.5  # from 1 m, sideways
    assert (e**2).sum() < 0.75 * (x0**2).sum()  # V fell, turn included


def test_a_plan_depends_on_its_point_alone():
    """Planned together or one by one, bit for bit: a sweep plans the same chunked or not."""
    x = random_states(7)
    controller = NSAMPC(**NSA_GAINS)
    together = plan_inputs(controller, x)[0]
    alone = np.concatenate([plan_inputs(controller, x[i : i + 1])[0] for i in range(7)])
    np.testing.assert_array_equal(together, alone)
    np.testing.assert_array_equal(plan_inputs(controller, x)[0], together)  # rerun


def test_the_planner_never_returns_a_plan_dearer_than_its_nominal():
    x = random_states(30)
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    limits = wheel_limits(x)

    def plan(controller):  # each on a model of its own: a first command, with no last plan
        model = UNICYCLE.prediction(None, TARGET, 0.02)
        return controller.plan(e, J, np.zeros_like(e), limits, model)

    plan_, costs = plan(NSAMPC(**NSA_GAINS))
    nominal, nominal_costs = plan(NSAMPC(**NSA_GAINS, iterations=0))
    assert (costs <= nominal_costs).all() and (costs < nominal_costs).any()
    nsa = NSA(**NSA_GAINS).command(e, J, 0 * e)  # the nominal's first knot, in the limits
    np.testing.assert_array_equal(nominal[:, 0], into_limits(nsa[:, None], limits)[:, 0])


def test_near_the_goal_the_samples_are_as_small_as_the_inputs_it_needs():
    """0.1-0.3 m from the target along the heading and 5-15 deg off its heading, the goal
    needs a slow drive and a slow turn. Samples at the scale of the inputs that would take
    the error away over the plan find a plan far cheaper than NSA's nominal. Samples at
    the scale of the wheels' range (the rule this replaced) turn so fast that the null
    weight rejects nearly all of them: 0.53-0.98 of the nominal here (docs/method.md,
    "NSA-MPC", "The samples' scale")."""
    r, heading = np.array([0.1, -0.2, 0.3, -0.2]), np.radians([-10.0, 5.0, -15.0, 12.0])
    x = np.column_stack([r * np.cos(heading), r * np.sin(heading), heading])
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)

    def cost(controller):
        model = UNICYCLE.prediction(None, TARGET, 0.02)
        return controller.plan(e, J, np.zeros_like(e), wheel_limits(x), model)[1]

    assert (cost(NSAMPC(**NSA_GAINS)) < 0.7 * cost(NSAMPC(**NSA_GAINS, iterations=0))).all()


@pytest.mark.parametrize(
    "end, scored, judged", [(8.0, 0.0, 0.0), (4.0, 0.0, 0.0), (4.0, 1.0, 0.0), (4.0, 1.0, 1.0)]
)
def test_the_residuals_square_to_the_plans_cost(end, scored, judged):
    """C = (|rE|^2 + |rU|^2) / 2, the null weight and the scored end included: the
    least-squares form a Gauss-Newton step descends is the cost the planner ranks by."""
    E, Js, U = RNG.normal(size=(9, 3)), RNG.normal(size=(9, 3, 2)), RNG.normal(size=(8, 2))
    weights, K = np.array([0.1, 1.0, 2.0, 0.5, 3.0]), np.array([1.0, 2.0, 0.5])
    rE, rU = plan_residuals.batch(E, Js, U, K, weights, end, scored, judged)
    cost = plan_cost.batch(E, Js, U, K, weights, end, scored, judged)
    np.testing.assert_allclose(((rE**2).sum() + (rU**2).sum()) / 2, cost, rtol=1e-12)
    assert (rE[int(end) + 1 :] == 0).all() and (rU[int(end) :] == 0).all()  # past the end


def test_the_levenberg_marquardt_steps_solve_the_damped_least_squares():
    D, r = RNG.normal(size=(12, 5)), RNG.normal(size=12)
    D[:, 3] *= 100.0  # inputs of other units: the damping scales by each column's length
    damping = np.array([0.0, 0.1, 10.0])
    steps = lm_steps.batch(D, r, damping)
    S = np.linalg.norm(D, axis=0)
    for x, mu in zip(steps, damping):
        A = np.vstack([D, np.sqrt(mu) * np.diag(S)])
        expected = np.linalg.lstsq(A, -np.concatenate([r, np.zeros(5)]), rcond=None)[0]
        np.testing.assert_allclose(x, expected, rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(steps[2]) < np.linalg.norm(steps[1]) < np.linalg.norm(steps[0])
    D[:, 2] = 0.0  # an input with no effect stays put; a damped step is not singular
    held = lm_steps.batch(D, r, damping)[1:]
    assert np.isfinite(held).all() and (held[:, 2] == 0).all()
    np.testing.assert_array_equal(lm_steps.batch(0 * D, r, damping), 0.0)
    D[4, 1] = np.nan  # a probe the model could not run: no step, rather than a NaN plan
    np.testing.assert_array_equal(lm_steps.batch(D, r, damping), 0.0)
    np.testing.assert_array_equal(lm_steps.batch(np.abs(D) + 1, r * np.inf, damping), 0.0)


def test_a_gauss_newton_round_lowers_the_plans_cost_on_the_model():
    """One round that also takes a Gauss-Newton step plans no dearer than sampling alone
    at the same rounds, and cheaper somewhere; the step alone (no samples) improves on the
    nominal; refine = 0 is the sampling planner, bit for bit."""
    x = random_states(30)
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    limits = wheel_limits(x, bound=3.0)

    def plan(**settings):
        model = UNICYCLE.prediction(None, TARGET, 0.02)
        return NSAMPC(**NSA_GAINS, **settings).plan(e, J, np.zeros_like(e), limits, model)

    _, sampled = plan(iterations=1)
    _, refined = plan(iterations=1, refine=1)
    _, nominal = plan(iterations=0)
    _, stepped = plan(iterations=0, refine=1)
    assert (refined <= sampled).all() and (refined < 0.99 * sampled).any()
    assert (stepped <= nominal).all() and (stepped < 0.99 * nominal).mean() > 0.5
    np.testing.assert_array_equal(plan(refine=0)[0], plan()[0])


@pytest.mark.parametrize(
    "bad",
    [
        {"knots": 0},
        {"refine": -1},
        {"refine": 0.5},
        {"samples": 2.5},
        {"iterations": -1},
        {"spread": 0.0},
        {"shrink": 1.5},
        {"plan_horizon": float("inf")},
        {"effort": -1.0},
        {"avoid": -0.1},
        {"constrain": 1},
        {"seed": True},
    ],
)
def test_bad_planner_settings_are_rejected(bad):
    with pytest.raises(ValueError, match="nsa_mpc"):
        NSAMPC(**NSA_GAINS, **bad)


def test_a_planner_needs_the_model_and_a_system_that_declares_one(tmp_path):
    x = random_states(2)
    e, J = UNICYCLE.error(TARGET, x), UNICYCLE.jacobian(x)
    with pytest.raises(ValueError, match="model of the plant"):
        MPC(**GAINS).command(e, J, np.zeros_like(e))
    assert controller_class("nsa_mpc") is NSAMPC and controller_class("mpc") is MPC

    class Unmodelled(Unicycle):  # a plug-in system that declares no model
        predicts = False

    text = benchmark_path(Unmodelled).read_text()
    spec = tmp_path / "b.toml"
    spec.write_text(text + '\n[controllers.plan]\ntype = "mpc"\nK = [1.0, 1.0, 1.0]\n')
    bench = load_benchmark(spec)
    with pytest.raises(ControllerError, match="does not declare yet"):
        bench.check(bench.make_system(Unmodelled))


def test_the_model_predicts_the_kinematics_it_declares():
    """One Euler step of the model is xdot = f + J(x) u."""
    x = random_states(5)
    u, f = RNG.normal(size=(5, 2)), RNG.normal(size=(5, 3))
    model = UNICYCLE.prediction(None, TARGET, 0.02)
    s = model.start(UNICYCLE.error(TARGET, x), f, 1)
    J = model.jacobian(s)
    np.testing.assert_allclose(J, UNICYCLE.jacobian(x))
    after = model.advance(s, J, u, 0.01)
    np.testing.assert_allclose(after.x, x + 0.01 * (f + bmv(J, u)))


@pytest.mark.parametrize("name", ["unicycle", "underwater_vehicle", "underwater_heave"])
def test_the_model_follows_the_simulated_motion_over_a_plan(name):
    """A held input over 1 s, on the physics and on the model from what the controller saw:
    the prediction misses by less than three quarters of the motion, per measure (a
    vehicle starting at rest in a current misses most: it takes the current's speed over
    seconds, the model at once). A J or a drift of the wrong sign misses by more than the
    motion itself."""
    cls = get_system(name)
    bench = default_benchmark(cls)
    system = bench.make_system(cls)
    x0 = bench.initial_states(system)[::7][:4]
    error, moved = prediction_error(system, bench, x0, 1.0)
    assert (np.median(error, axis=0) < 0.75 * np.median(moved, axis=0)).all(), (error, moved)
