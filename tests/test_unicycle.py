"""The unicycle model and the closed loop under MuJoCo physics."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

from nsa.benchmark import default_benchmark
from nsa.control.limits import limit_controls
from nsa.run.metrics import null_line_distance
from nsa.run.rollout import rollout
from nsa.systems import OneData, Unicycle, get_system
from nsa.systems.actuators import ForceEnvelope

TARGET = np.array([0.0, 0.0, np.pi / 3])
TOL = np.array([0.01, 1.0])
# The controllers with the benchmark's own gains.
CONTROLLERS = default_benchmark(get_system("unicycle")).build_controllers()
IKC, NSA = CONTROLLERS["ikc"], CONTROLLERS["nsa"]


@pytest.fixture(scope="module")
def uni():
    return Unicycle()


def test_geometry_and_limits_come_from_the_model(uni):
    """The radius and track the input map uses are those of the simulated wheels: the
    wheels' world positions after forward kinematics, and their height off the floor."""
    m, d = uni.model, mujoco.MjData(uni.model)
    mujoco.mj_forward(m, d)
    left, right = d.geom("left_wheel").xpos, d.geom("right_wheel").xpos
    assert uni.track == pytest.approx(np.linalg.norm(left - right))
    assert uni.wheel_radius == pytest.approx(left[2])  # the hub rests one radius up
    assert uni.dt == pytest.approx(0.002)
    # the wheel-speed limit is the set-point's range, the torque limit the gearmotors' line
    assert m.actuator_ctrllimited.all()
    assert list(ForceEnvelope.of(m).motors) == [0, 1]
    # Forward speed v drives both wheels at v / r; yaw rate turns them in opposition.
    wheels = np.array([[0.5, 0.0], [0.0, 1.0]]) @ uni.input_map.T
    np.testing.assert_allclose(wheels[0], 0.5 / uni.wheel_radius)
    assert wheels[1, 0] == pytest.approx(-wheels[1, 1])


def test_set_state_and_observe_round_trip(uni):
    d = mujoco.MjData(uni.model)
    x0 = np.array([[0.3, -1.2, 2.5]])
    uni.set_state(OneData(d), x0)
    mujoco.mj_forward(uni.model, d)
    np.testing.assert_allclose(uni.observe(OneData(d)).x, x0, atol=1e-12)


@pytest.mark.parametrize("u", [(0.4, 0.0), (0.0, 1.5), (0.3, -0.8)])
def test_jacobian_matches_simulated_motion(uni, u):
    """Hold u until the wheel servos settle, then compare the state's rate of change over
    one step with J(x) u: the contact, not the code, has to make the robot a unicycle."""
    m, d = uni.model, mujoco.MjData(uni.model)
    uni.set_state(OneData(d), np.array([[0.0, 0.0, 0.7]]))
    mujoco.mj_forward(m, d)
    d.ctrl[:] = uni.actuator_controls(np.array([u]), OneData(d))[0]
    mujoco.mj_step(m, d, nstep=500)
    obs = uni.observe(OneData(d))
    x_before = obs.x.copy()
    mujoco.mj_step(m, d, nstep=25)
    x_after = uni.observe(OneData(d)).x
    rate = uni.error(x_after, x_before)[0] / (25 * uni.dt)  # wrapped difference
    predicted = obs.J[0] @ np.array(u)
    np.testing.assert_allclose(rate, predicted, atol=0.03 * np.abs(u).max())


def test_limit_controls_on_ranges_without_zero():
    """A one-way thruster [0, hi] asked to reverse is switched off, not made to zero the
    other actuators' commands; a range [lo > 0, hi] is met; the rest keep their common
    scale and so their direction."""
    ranges = np.array([[0.0, 10.0], [-5.0, 5.0], [-5.0, 5.0], [2.0, 8.0]])
    ctrl = np.array(
        [
            [-3.0, 10.0, -2.0, 0.0],  # thruster 0 reversed, actuator 1 too fast
            [20.0, 1.0, 1.0, 4.0],  # thruster 0 too fast: all scale by 1/2
            [1.0, 1.0, 1.0, 1.0],
        ]
    )  # below actuator 3's lower bound
    out, limited = limit_controls(ctrl, ranges)
    assert (out >= ranges[:, 0]).all() and (out <= ranges[:, 1]).all()
    np.testing.assert_allclose(out[0], [0.0, 5.0, -1.0, 2.0])
    np.testing.assert_allclose(out[1], [10.0, 0.5, 0.5, 2.0])
    np.testing.assert_allclose(out[2], [1.0, 1.0, 1.0, 2.0])
    np.testing.assert_array_equal(limited, [True, True, True])


def test_limit_controls_keeps_direction_and_range():
    rng = np.random.default_rng(1)
    ctrl = rng.normal(scale=40, size=(500, 2))
    ranges = np.array([[-20.0, 20.0], [-10.0, 30.0]])
    out, scaled = limit_controls(ctrl, ranges)
    assert (out >= ranges[:, 0] - 1e-12).all() and (out <= ranges[:, 1] + 1e-12).all()
    cross = out[:, 0] * ctrl[:, 1] - out[:, 1] * ctrl[:, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)
    assert scaled.any() and not scaled.all()
    np.testing.assert_array_equal(out[~scaled], ctrl[~scaled])


def _run_recording(uni, controller, x0, horizon):
    seen = {"ctrl": [], "qvel": [], "x": []}

    def observer(k, batch, diverged):
        seen["ctrl"].append(batch.ctrl.copy())
        seen["qvel"].append(batch.qvel[:, :6].copy())
        seen["x"].append(uni.observe(batch).x)

    r = rollout(uni, controller, x0, TARGET, horizon, TOL, progress=False, observer=observer)
    return r, {k: np.array(v) for k, v in seen.items()}


def test_actuator_limits_honoured_and_no_side_slip(uni):
    """Far starts make NSA saturate; every command it writes stays in ctrlrange (MuJoCo
    would clip it per wheel, turning the robot elsewhere), and the axle centre slips
    sideways at most 4 cm/s (mean below 5 mm/s). In the hardest turns a gearmotor's 0.64 N m
    at rest is 12.7 N at the tyre, about the tyre's grip (mu m g / 2 = 12.5 N), so the
    tyres slide a little: 3.1 cm/s at most here, against 2.5 under the old 0.3 N m servos."""
    x0 = np.array([[2.0, 2.0, np.pi / 2], [-2.0, 0.5, np.pi / 2], [0.5, -1.5, -2.0]])
    r, seen = _run_recording(uni, NSA, x0, 4.0)
    lo, hi = uni.model.actuator_ctrlrange.T
    assert (seen["ctrl"] >= lo - 1e-12).all() and (seen["ctrl"] <= hi + 1e-12).all()
    assert (np.abs(seen["ctrl"]) >= hi - 1e-9).any()  # the limits were reached
    assert r.records["saturation"].min() > 0
    heading = seen["x"][..., 2]
    lateral = -np.sin(heading) * seen["qvel"][..., 0] + np.cos(heading) * seen["qvel"][..., 1]
    assert np.abs(lateral).max() < 0.04
    assert np.abs(lateral).mean() < 0.005


def test_rollout_is_deterministic(uni):
    x0 = np.array([[1.0, -1.0, np.pi / 2], [-1.5, 1.5, np.pi / 2]])
    a = rollout(uni, NSA, x0, TARGET, 2.0, TOL, progress=False)
    b = rollout(uni, NSA, x0, TARGET, 2.0, TOL, progress=False)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    for key in a.records:
        np.testing.assert_array_equal(a.records[key], b.records[key])


def test_diverged_simulation_is_marked_and_the_rest_go_on(uni):
    """A non-finite initial state makes MuJoCo warn and reset that simulation; it is
    marked diverged and never converged, and its neighbours run as they would alone."""
    good = np.array([[0.5, 0.5, np.pi / 2], [-0.5, 0.3, np.pi / 2]])
    x0 = np.vstack([good[:1], [[np.nan, 0.0, 0.0]], good[1:]])
    r = rollout(uni, NSA, x0, TARGET, 20.0, TOL, progress=False)
    alone = rollout(uni, NSA, good, TARGET, 20.0, TOL, progress=False)
    np.testing.assert_array_equal(r.records["diverged"], [False, True, False])
    assert not r.records["converged"][1]
    np.testing.assert_array_equal(r.records["converged"][[0, 2]], alone.records["converged"])
    assert alone.records["converged"].all()
    np.testing.assert_array_equal(r.trajectory[[0, 2]], alone.trajectory)


def test_a_diverged_run_is_recorded_as_diverged_not_as_reaching_the_goal(uni):
    """MuJoCo resets a diverged simulation to the model's default pose, which here is the
    target itself: the run must not count as converged, its path must end where it
    failed, and the reason is kept. The neighbour runs as it would alone."""
    target = np.zeros(3)  # the default pose: (0, 0) facing +x
    x0 = np.array([[0.5, 0.5, np.pi / 2], [-0.5, 0.3, np.pi / 2]])

    def kick(k, batch, diverged):
        if k == 100:
            batch.qvel[0, :3] = 1e12

    r = rollout(uni, NSA, x0, target, 3.0, TOL, progress=False, observer=kick)
    alone = rollout(uni, NSA, x0[1:], target, 3.0, TOL, progress=False)
    assert r.records["diverged"][0] and not r.records["converged"][0]
    assert "MuJoCo" in r.records["failure"][0] and r.records["failure"][1] == ""
    assert np.isnan(r.records["final_state"][0]).all()
    after = r.times > 101 * uni.dt
    assert np.isnan(r.trajectory[0, after]).all()
    assert np.isfinite(r.trajectory[0, r.times <= 100 * uni.dt]).all()
    np.testing.assert_array_equal(r.trajectory[1], alone.trajectory[0])


class SingularForSim1(Unicycle):
    """The unicycle, but simulation 1 sees a rank-one J, as at a kinematic singularity."""

    def observe(self, sim):
        obs = super().observe(sim)
        obs.J[1, :, 1] = 0.0
        return obs


def test_a_singular_J_fails_its_point_and_the_sweep_goes_on():
    uni = SingularForSim1()
    x0 = np.array([[0.5, 0.5, np.pi / 2], [-0.5, 0.3, np.pi / 2], [1.0, -1.0, np.pi / 2]])
    r = rollout(uni, NSA, x0, TARGET, 2.0, TOL, progress=False)
    alone = rollout(Unicycle(), NSA, x0[[0, 2]], TARGET, 2.0, TOL, progress=False)
    np.testing.assert_array_equal(r.records["diverged"], [False, True, False])
    assert "non-finite command" in r.records["failure"][1]
    np.testing.assert_array_equal(r.trajectory[[0, 2]], alone.trajectory)


def test_ikc_stalls_on_the_null_space_line_and_nsa_reaches_the_goal(uni):
    x0 = np.array([[1.0, 1.0, np.pi / 2], [-1.5, 0.5, np.pi / 2], [1.5, -1.0, np.pi / 2]])
    ikc = rollout(uni, IKC, x0, TARGET, 30.0, TOL, progress=False)
    nsa = rollout(uni, NSA, x0, TARGET, 30.0, TOL, progress=False)
    assert not ikc.records["converged"].any()
    assert nsa.records["converged"].all()
    assert null_line_distance(uni, TARGET, ikc.records["final_state"])["max"] < 0.002


def test_divergence_during_the_run(uni):
    """Mid-run failures: a simulation kicked to an absurd speed (MuJoCo warns and resets
    it) and one whose controller returns NaN are marked diverged from then on; the
    others run exactly as they would alone."""
    x0 = np.array([[0.5, 0.5, np.pi / 2], [-0.5, 0.3, np.pi / 2], [0.8, -0.4, np.pi / 2]])

    def kick(k, batch, diverged):
        if k == 100:
            batch.qvel[0, :3] = 1e12

    class NaNFor2:
        """NSA, but from its 151st call on it commands NaN for simulation 2."""

        name = "nsa"
        calls = 0

        def command(self, e, J, f, limits=None):
            u = NSA.command(e, J, f)
            if self.calls > 150:
                u[2] = np.nan
            self.calls += 1
            return u

    r = rollout(uni, NaNFor2(), x0, TARGET, 2.0, TOL, progress=False, observer=kick)
    alone = rollout(uni, NSA, x0[1:2], TARGET, 2.0, TOL, progress=False)
    np.testing.assert_array_equal(r.records["diverged"], [True, False, True])
    assert not r.records["converged"][[0, 2]].any()
    assert np.isnan(r.records["final_error"][[0, 2]]).all()
    np.testing.assert_array_equal(r.trajectory[1], alone.trajectory[0])


def test_nsa_converges_from_near_goal_starts_that_stalled_on_a_soft_tyre(uni):
    """Starts near the target at about its heading, drawn by the all-heading sweep (seed 1):
    with MuJoCo's default 20 ms tyre contact the wheel servos drove a contact mode near
    50 rad/s, NSA's circling lost its lateral progress and the robot hovered 4-8 cm from the
    goal on the null-space line for all 40 s; the kinematic twin converges from both."""
    x0 = np.array(
        [[0.34445, -0.31027, np.deg2rad(50.728)], [-0.47756, -0.06594, np.deg2rad(62.714)]]
    )
    r = rollout(uni, NSA, x0, TARGET, 40.0, TOL, progress=False)
    assert r.records["converged"].all()
