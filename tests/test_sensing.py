"""Control period, measurement delay and sensor noise in the closed loop."""

import numpy as np
import pytest

from nsa.benchmark import default_benchmark
from nsa.benchmark.sensing import Measurement, Sensing, SensingError
from nsa.control.limits import limit_controls
from nsa.run.rollout import rollout
from nsa.systems import Unicycle, get_system
from nsa.systems.actuators import actuator_ranges

BENCH = default_benchmark(get_system("unicycle"))
NSA = BENCH.build_controllers()["nsa"]
TARGET = np.array([0.0, 0.0, np.pi / 3])
TOL = np.array([0.01, 1.0])
X0 = np.array([[1.0, 1.0, np.pi / 2], [-1.5, 0.5, 0.0]])


@pytest.fixture(scope="module")
def uni():
    return Unicycle()


def _run(uni, sensing, horizon=0.5):
    seen = {"ctrl": [], "x": []}

    def observer(k, batch, diverged):
        seen["ctrl"].append(batch.ctrl.copy())  # the command applied in the step before k
        seen["x"].append(uni.observe(batch).x)

    r = rollout(
        uni, NSA, X0, TARGET, horizon, TOL, sensing=sensing, progress=False, observer=observer
    )
    return r, np.array(seen["ctrl"]), np.array(seen["x"])


def _command(uni, x):
    obs = uni.jacobian(x)
    u = NSA.command(uni.error(TARGET, x), obs, np.zeros_like(x))
    return limit_controls(u @ uni.input_map.T, actuator_ranges(uni.model)[0])[0]


def test_command_is_held_for_the_control_period(uni):
    hold = 10
    _, ctrl, x = _run(uni, Sensing(control_period=hold * uni.dt))
    applied = ctrl[1:]  # applied[k]: the command of step k
    for k in range(0, len(applied) - hold, hold):
        np.testing.assert_array_equal(applied[k : k + hold], np.repeat(applied[k : k + 1], hold, 0))
        np.testing.assert_allclose(applied[k], _command(uni, x[k]), rtol=1e-9, atol=1e-12)
    assert np.abs(np.diff(applied[::hold], axis=0)).max() > 0


def test_command_uses_the_delayed_measurement(uni):
    lag = 5
    _, ctrl, x = _run(uni, Sensing(delay=lag * uni.dt))
    applied = ctrl[1:]
    for k in (lag, lag + 7, 100, len(applied) - 1):
        np.testing.assert_allclose(applied[k], _command(uni, x[k - lag]), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(applied[0], _command(uni, x[0]), rtol=1e-9, atol=1e-12)
    assert not np.allclose(applied[100], _command(uni, x[100]))


def test_noise_is_seeded_and_convergence_is_judged_on_the_true_state(uni):
    noisy = Sensing(noise={"x": 0.001, "y": 0.001, "heading": 0.1}, seed=3)
    a, ctrl_a, x_a = _run(uni, noisy)
    b, ctrl_b, _ = _run(uni, noisy)
    c, ctrl_c, _ = _run(uni, Sensing(noise=noisy.noise, seed=4))
    ideal, ctrl_i, _ = _run(uni, Sensing())
    np.testing.assert_array_equal(ctrl_a, ctrl_b)
    assert not np.array_equal(ctrl_a, ctrl_c) and not np.array_equal(ctrl_a, ctrl_i)
    # the recorded error is that of the true final state, not of a noisy measurement
    true_final = uni.measure(uni.error(TARGET, x_a[-1]))
    np.testing.assert_allclose(a.records["final_error"], true_final, rtol=1e-12)


@pytest.mark.parametrize(
    "sensing, needle",
    [
        (Sensing(control_period=0.003), "whole number of physics steps"),
        (Sensing(control_period=0.0), "positive"),
        (Sensing(delay=-0.002), "non-negative"),
        (Sensing(delay=0.001), "whole number"),
        (Sensing(noise={"z": 1.0}), "unknown state components z"),
        (Sensing(noise={"x": -1.0}), "noise of x"),
        (Sensing(noise={"x": float("nan")}), "noise of x"),
        (Sensing(seed=-1), "seed"),
    ],
)
def test_bad_sensing_rejected(uni, sensing, needle):
    with pytest.raises(SensingError, match=needle):
        sensing.validate(uni.state_names, uni.dt)


# ---- the rates an inner loop measures (the underwater vehicle's DVL and gyro) --------------
def test_a_vehicles_inner_loops_read_their_rates_with_the_sensors_noise():
    """actuator_map with noise on (surge, sway, yaw rate) is the loops' law on the noisy
    rates: the feedback on the measured surge speed and yaw rate, and the controller's
    drag model at the noisy velocity, fed forward."""
    from tests.test_underwater_vehicle import _hull_batch

    uv = get_system("underwater_vehicle")()
    velocity = np.array([[0.8, 0.05, 0.1], [-0.3, 0.0, -0.2]])
    batch = _hull_batch(uv, np.array([0.4, -1.0]), velocity)
    noise = np.array([[0.02, -0.01, 0.003], [-0.05, 0.02, 0.0]])  # m/s, m/s, rad/s
    G, c = uv.actuator_map(batch, noise)
    u, v, r = (velocity + noise).T
    X, _, _, N = uv.hull.forces(u, v, np.zeros_like(u), r)
    loops = np.stack([-uv._gain[0] * u - X, -uv._gain[1] * r - N], axis=-1)
    np.testing.assert_allclose(c, loops @ uv._thrusts.T, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(G, uv.actuator_map(batch)[0])
    assert not np.allclose(c, uv.actuator_map(batch)[1])


def test_rate_noise_is_seeded_in_deg_per_s_and_its_names_are_checked():
    uv = get_system("underwater_vehicle")()
    x0 = np.array([[2.0, 2.0, np.pi / 2, 0.0, 0.0], [-1.0, 1.0, 0.0, 0.2, 1.0]])
    tol = np.array([0.05, 2.0])

    def run(sensing, points=None):
        return rollout(
            uv, IKC_UV, x0, np.zeros(3), 2.0, tol, sensing=sensing, progress=False, points=points
        ).trajectory

    dvl = Sensing(noise={"surge_speed": 0.01, "yaw_rate": 0.5}, seed=2)
    std = Measurement(uv, dvl, np.arange(2)).rate_std  # the gyro's in deg/s, read in rad/s
    np.testing.assert_allclose(std, [0.01, 0.0, np.radians(0.5)], rtol=1e-12)
    a, b = run(dvl), run(dvl)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, run(Sensing()))
    assert not np.array_equal(a, run(Sensing(noise=dvl.noise, seed=3)))
    # each point's noise is its own: the second alone, as point 1, moves as it did
    alone = rollout(
        uv, IKC_UV, x0[1:], np.zeros(3), 2.0, tol, sensing=dvl, progress=False,
        points=np.array([1]),
    ).trajectory  # fmt: skip
    np.testing.assert_array_equal(alone[0], a[1])
    with pytest.raises(SensingError, match="its inner loops measure surge_speed"):
        Sensing(noise={"heave_speed": 0.1}).validate(uv.state_names, uv.dt, uv.rate_names)
    Sensing(noise=dvl.noise).validate(uv.state_names, uv.dt, uv.rate_names)


IKC_UV = default_benchmark(get_system("underwater_vehicle")).build_controllers()["ikc"]
