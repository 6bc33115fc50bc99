"""Actuators against their datasheets: every DC motor of models/ gives, at full command, the
torque of its datasheet's torque-speed line at three speeds; the runner's force envelope is
that line, so saturation is counted against it; and the servos' loop gains are read alike
for every actuator type."""

import copy
from dataclasses import dataclass

import numpy as np
import pytest

from nsa.control import BaseController
from nsa.control.limits import at_bound
from nsa.core.gl import import_mujoco
from nsa.run.rollout import rollout
from nsa.systems import get_system, system_names
from nsa.systems.actuators import DCMOTOR, SPEED_GAIN, ForceEnvelope, servo_gains

mujoco = import_mujoco()

# The datasheet of every DC motor in models/, at its output shaft, written here apart from
# the model so that the test checks the model against it: (system, actuator) -> (stall
# torque N m, no-load speed rad/s, the driver's torque (current) limit N m or None, source).
TAIL = (0.1765, 10.47, None, "SG90/MG90S, 4.8 V: 1.8 kgf cm, 0.10 s / 60 deg")
XM540 = (10.6, 3.142, None, "Dynamixel XM540-W270, 12 V: 10.6 N m, 30 rpm")
WHEEL = (0.253, 458.7, 0.0553, "maxon EC 45 flat 30 W, 24 V: 253 mN m, 4380 rpm, 55.3 mN m")
GEARMOTOR = (0.6355, 29.32, None, "Pololu 34:1 25D HP 6 V: 90 oz in, 280 RPM")
DATASHEETS = {
    ("tailed_robot", "tail_pitch"): TAIL,
    ("tailed_robot", "tail_yaw"): TAIL,
    ("floating_arm", "shoulder_yaw"): XM540,
    ("floating_arm", "shoulder_pitch"): XM540,
    ("floating_arm", "elbow"): (1.9, 7.330, None, "Dynamixel XC430-W240, 12 V: 1.9 N m, 70 rpm"),
    ("floating_arm", "wrist"): (0.60, 13.51, None, "Dynamixel XC330-M181, 5 V: 0.60 N m, 129 rpm"),
    ("floating_arm", "wheel_x"): WHEEL,
    ("floating_arm", "wheel_y"): WHEEL,
    ("unicycle", "left_wheel"): GEARMOTOR,
    ("unicycle", "right_wheel"): GEARMOTOR,
}


# Every thruster in models/, its datasheet: (forward thrust N, reverse thrust N, lag s).
T200 = (36.4, 28.6, 0.1, "Blue Robotics T200, 12 V: 3.71 kgf forward, 2.92 kgf reverse")
THRUSTERS = {
    ("underwater_vehicle", "thruster_left"): T200,
    ("underwater_vehicle", "thruster_right"): T200,
    ("underwater_heave", "thruster_left"): T200,
    ("underwater_heave", "thruster_right"): T200,
    ("underwater_heave", "thruster_heave"): T200,
}


# The package's own systems: each of its actuators is a part with a datasheet here. A system
# registered by another package brings its own actuators.
OWN = [name for name in system_names() if get_system(name).__module__.startswith("nsa.")]


def motors():
    """(system name, model, actuator index) of every DC motor of the package's systems."""
    out = []
    for name in OWN:
        model = get_system(name)().model
        for i in np.flatnonzero(model.actuator_gaintype == DCMOTOR):
            out.append((name, model, int(i)))
    return out


MOTORS = motors()  # the models loaded once, for the test ids and the cases alike


def test_every_dc_motor_has_a_datasheet():
    found = {(name, model.actuator(i).name) for name, model, i in MOTORS}
    assert found, "no DC motor in models/"
    assert found == set(DATASHEETS)


def test_every_actuator_is_a_motor_or_a_thruster_of_a_datasheet():
    found = set()
    for name in OWN:
        model = get_system(name)().model
        found |= {(name, model.actuator(i).name) for i in range(model.nu)}
    assert found == set(DATASHEETS) | set(THRUSTERS)


THRUSTER_CASES = [
    (name, get_system(name)().model, actuator) for name, actuator in THRUSTERS
]  # fmt: skip


@pytest.mark.parametrize(
    "name, model, actuator", THRUSTER_CASES, ids=[f"{n}-{a}" for n, _, a in THRUSTER_CASES]
)
def test_thrust_matches_its_datasheet(name, model, actuator):
    """Three points of the thrust range, held until settled: beyond full forward (the
    datasheet's forward thrust), beyond full reverse (its smaller reverse thrust), and a
    thrust inside (given as commanded); and the spin-up lag: 63% after one time constant."""
    forward, reverse, lag, _ = THRUSTERS[(name, actuator)]
    i = model.actuator(actuator).id
    for command, thrust in ((1e3, forward), (-1e3, -reverse), (10.0, 10.0)):
        d = mujoco.MjData(model)
        d.ctrl[i] = command
        steps = round(10 * lag / model.opt.timestep)
        for _ in range(steps):
            mujoco.mj_step(model, d)
        assert d.actuator_force[i] == pytest.approx(thrust, rel=1e-3)
    d = mujoco.MjData(model)
    d.ctrl[i] = 10.0
    for _ in range(round(lag / model.opt.timestep)):
        mujoco.mj_step(model, d)
    mujoco.mj_forward(model, d)
    assert d.actuator_force[i] == pytest.approx(10.0 * (1 - np.exp(-1)), rel=1e-6)


def torque_at(model, i, speed, ctrl):
    """MuJoCo's force of actuator i with its joint at `speed` (the rest at rest) and its
    set-point `ctrl` (other actuators at zero)."""
    d = mujoco.MjData(model)
    d.qvel[model.jnt_dofadr[model.actuator_trnid[i, 0]]] = speed
    d.ctrl[i] = ctrl
    mujoco.mj_forward(model, d)
    return d.actuator_force[i], d.actuator_velocity.copy(), d.actuator_force.copy()


@pytest.mark.parametrize(
    "name, model, i", MOTORS, ids=[f"{s}-{m.actuator(i).name}" for s, m, i in MOTORS]
)
def test_dc_motor_torque_speed_line_matches_its_datasheet(name, model, i):
    stall, no_load, limit, _ = DATASHEETS[(name, model.actuator(i).name)]
    limit = np.inf if limit is None else limit
    hi = model.actuator_ctrlrange[i, 1]  # the set-point's range, for the in-range case
    # The motor itself, probed with set-points far beyond any speed: a slow servo's range
    # (the arm's 0.3 rad/s) never asks for its stall torque.
    far = 1e4
    model = copy.copy(model)
    model.actuator_ctrlrange[i] = -far, far
    envelope = ForceEnvelope.of(model)
    for fraction in (0.0, 0.5, 0.9):  # three points of the line, both ways
        for sign in (1.0, -1.0):
            speed = sign * fraction * no_load
            force, velocity, forces = torque_at(model, i, speed, sign * far)
            line = sign * min(stall * (1.0 - fraction), limit)
            assert force == pytest.approx(line, rel=2e-3, abs=1e-6), speed
            bounds = envelope.at(velocity[None])[0, i]
            assert bounds[0 if sign < 0 else 1] == pytest.approx(force, abs=1e-12)
            assert at_bound(forces[None], envelope.at(velocity[None]))[0]
    # braking: full reverse command while turning forwards gives more than stall
    force, _, _ = torque_at(model, i, 0.5 * no_load, -far)
    assert force == pytest.approx(-min(1.5 * stall, limit), rel=2e-3)
    # inside the envelope: a set-point just above the speed is no saturation
    speed = min(0.5 * no_load, 0.5 * hi)
    force, velocity, forces = torque_at(model, i, speed, speed + 0.01 * hi)
    assert 0 < force < min(stall * (1 - speed / no_load), limit)
    assert not at_bound(forces[None], envelope.at(velocity[None]))[0]


SERVOS = """
<mujoco>
  <worldbody><body><joint name="a" type="hinge"/><geom size=".1" mass="1"/></body>
  <body pos="1 0 0"><joint name="b" type="hinge"/><geom size=".1" mass="1"/></body></worldbody>
  <actuator>
    <velocity joint="a" kv="0.7" ctrlrange="-5 5" forcerange="-1 1"/>
    <dcmotor joint="b" nominal="12 10.6 3.14" input="vel" controller="0 0 3.5 0 0 12"/>
  </actuator>
</mujoco>
"""


def test_servo_gains_read_kv_and_kd_alike():
    model = mujoco.MjModel.from_xml_string(SERVOS)
    np.testing.assert_allclose(servo_gains(model, np.arange(2)), [0.7, 3.5], rtol=1e-9)
    assert model.actuator_gainprm[1, SPEED_GAIN] == 3.5


@dataclass(frozen=True)
class SpinTail(BaseController):
    """Both tail joints at a constant rate, well inside the set-point range."""

    name = "spin_tail"

    def command(self, e, J, f, limits=None):
        return np.full((len(e), 2), 5.0)


def test_rollout_counts_saturation_on_the_torque_speed_line():
    """From rest, 5 rad/s asks 0.5 N m of a 0.18 N m servo: the tail accelerates on the
    torque-speed line for its first few steps (in flight the body turns the other way, so
    the tail's effective inertia is small), with its set-point inside the control range:
    only the envelope can call those steps saturated (these servos have no force box)."""
    robot = get_system("tailed_robot")()
    x0 = np.zeros((1, len(robot.initial_names)))
    x0[0, robot.n + 3] = 1.0  # in flight, 1 m up
    out = rollout(robot, SpinTail(), x0, np.zeros(3), 0.05, np.array([1.0]), progress=False)
    assert 0.0 < out.records["saturation"][0] < 0.5


def test_the_envelope_follows_motor_constants_swept_per_simulation():
    """A benchmark may sweep a motor's resistance per simulation ([model.NAME] tables):
    the envelope reads each simulation's own, as MuJoCo's force does."""
    model = get_system("tailed_robot")().model
    batch = mujoco.batch.Batch(model, 2)
    batch.expand("actuator_gainprm")[1, :, 0] *= 2.0  # R doubled: half the stall torque
    batch.reset()
    force, velocity = batch.actuator_force, batch.actuator_velocity  # bound: filled
    batch.ctrl[:] = 10.0  # at rest, 1 N m asked of a 0.18 N m motor: on the line
    batch.forward()
    envelope = ForceEnvelope.of(model, gainprm=batch.expanded("actuator_gainprm"))
    upper = envelope.at(np.array(velocity))[..., 1]
    np.testing.assert_allclose(upper, force, rtol=1e-12)
    np.testing.assert_allclose(upper[1], upper[0] / 2, rtol=1e-12)


def test_the_envelope_follows_force_limits_swept_per_simulation():
    """The reaction wheels' current limit halved in one of two simulations: that
    simulation's wheels saturate at the halved torque, and the envelope says so."""
    model = get_system("floating_arm")().model
    wheel = model.actuator("wheel_x").id
    batch = mujoco.batch.Batch(model, 2)
    batch.expand("actuator_forcerange")[1, wheel] /= 2.0
    batch.reset()
    force, velocity = batch.actuator_force, batch.actuator_velocity  # bound: filled
    batch.ctrl[:, wheel] = 440.0  # at rest: far more than the current limit asked
    batch.forward()
    envelope = ForceEnvelope.of(model, batch.expanded("actuator_forcerange"))
    upper = envelope.at(np.array(velocity))[:, wheel, 1]
    np.testing.assert_allclose(upper, force[:, wheel], rtol=1e-12)
    np.testing.assert_allclose(upper, [0.0553, 0.0553 / 2], rtol=1e-12)
