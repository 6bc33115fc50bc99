"""The floating arm as a benchmark system: J against mj_angmomMat and against the simulated
motion, J fresh after a step, the null direction, the arm's range kept by the commands and
bad initial conditions refused in one line."""

import mujoco
import mujoco.batch
import numpy as np
import pytest

from nsa.control import NSA
from nsa.core.errors import SpecError
from nsa.core.linalg import null_direction
from nsa.run.rollout import rollout
from nsa.systems import OneData, get_system, so3

POS = mujoco.mjtStage.mjSTAGE_POS
INPUTS = ("shoulder_yaw", "shoulder_pitch", "elbow", "wrist", "wheel_x", "wheel_y")


@pytest.fixture(scope="module")
def arm():
    return get_system("floating_arm")()


def starts(arm, n, seed):
    """Random attitudes up to about 70 deg and arm poses inside 80% of the ranges, in rad."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 7))
    x[:, :3] = rng.uniform(-0.7, 0.7, (n, 3))
    lo, hi = arm.arm_range.T
    x[:, 3:] = rng.uniform(0.8 * lo, 0.8 * hi, (n, 4))
    return x


def placed(arm, x0):
    batch = mujoco.batch.Batch(arm.model, len(x0), nthread=1)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    arm.set_state(batch, x0)
    batch.forward()
    return batch


def test_J_equals_the_map_from_mj_angmomMat(arm):
    x0 = starts(arm, 6, 1)
    obs = arm.observe(placed(arm, x0))
    m = arm.model
    root = m.joint("root").dofadr[0]
    cols = [m.joint(j).dofadr[0] for j in INPUTS]
    for i, x in enumerate(x0):
        d = mujoco.MjData(m)
        arm.set_state(OneData(d), x[None])
        mujoco.mj_forward(m, d)
        A = np.zeros((3, m.nv))
        mujoco.mj_angmomMat(m, d, A, m.body("base").id)
        Jb = -np.linalg.solve(A[:, root + 3 : root + 6], A[:, cols])
        np.testing.assert_allclose(obs.J[i, :3], so3.right_jacobian_inv(x[:3]) @ Jb, atol=1e-9)
        np.testing.assert_array_equal(obs.J[i, 3:], np.eye(4, 6))
        np.testing.assert_allclose(obs.x[i], x, atol=1e-9)
        np.testing.assert_allclose(obs.f[i], 0.0, atol=1e-12)  # at rest: no momentum


def test_J_predicts_the_simulated_motion(arm):
    """Servo set-points held for 2 s: integrating xdot = f + J qdot with the joints' actual
    rates follows the simulated attitude and arm angles."""
    x0 = starts(arm, 4, 2) * 0.5
    batch = placed(arm, x0)
    rng = np.random.default_rng(5)
    batch.ctrl[:] = np.column_stack(
        [rng.uniform(-0.2, 0.2, (4, 4)), rng.uniform(-300, 300, (4, 2))]
    )
    m = arm.model
    dof = [m.joint(j).dofadr[0] for j in INPUTS]
    start = arm.observe(batch).x
    x = start.copy()
    for _ in range(200):
        before = arm.observe(batch)
        qdot_a = batch.qvel[:, dof].copy()
        batch.step(stage=POS)
        after = arm.observe(batch)
        xdot_a = before.f + np.einsum("bij,bj->bi", before.J, qdot_a)
        xdot_b = after.f + np.einsum("bij,bj->bi", after.J, batch.qvel[:, dof])
        x = x + 0.5 * (xdot_a + xdot_b) * arm.dt  # trapezoid
    turned = np.rad2deg(np.linalg.norm(so3.error(after.x[:, :3], start[:, :3]), axis=1))
    assert (turned > 5).all(), turned  # the base did turn a lot
    err = np.rad2deg(np.linalg.norm(so3.error(after.x[:, :3], x[:, :3]), axis=1))
    assert (err < 0.01).all(), err
    np.testing.assert_allclose(after.x[:, 3:], x[:, 3:], atol=np.deg2rad(0.05))


def test_J_is_fresh_after_a_step(arm):
    """Stepped with the system's observe_stage, J is that of the new state, not the old."""
    assert arm.observe_stage == int(POS)
    x0 = starts(arm, 2, 3)
    batch = placed(arm, x0)
    batch.ctrl[:] = [[0.3, -0.3, 0.3, 0.3, 500, -500]] * 2
    for _ in range(50):
        batch.step(stage=arm.observe_stage)
    J = arm.observe(batch).J
    fresh = arm.observe(placed(arm, arm.observe(batch).x)).J  # recomputed from scratch
    np.testing.assert_allclose(J, fresh, atol=1e-9)


def test_the_null_direction_is_the_base_yaw_coupled_to_the_arm(arm):
    """The wheels act about base x and y: at an upright attitude the null direction of J+
    has no base x, y part beyond what the arm's coupling gives, and its base part lies
    along z with its arm part on the shoulder yaw."""
    x0 = np.zeros((1, 7))
    x0[0, 4:] = np.deg2rad([30.0, -60.0, 30.0])
    obs = arm.observe(placed(arm, x0))
    t = null_direction.batch(obs.J)[0]
    np.testing.assert_allclose(t @ obs.J[0], 0.0, atol=1e-12)
    base, joints = t[:3], t[3:]
    assert abs(base[2]) > 10 * max(abs(base[0]), abs(base[1])), t
    assert abs(joints[0]) > 5 * np.abs(joints[1:]).max(), t


def test_commands_keep_the_arm_range(arm):
    """NSA on a start near the stops: the slowed commands keep every joint off its stop."""
    lo, hi = arm.arm_range.T
    x0 = np.zeros((2, 7))
    x0[:, :3] = [[0.3, -0.2, 0.5], [-0.4, 0.3, -0.6]]
    x0[0, 3:] = 0.95 * hi
    x0[1, 3:] = 0.95 * lo
    target = np.zeros(7)
    target[3:] = 0.9 * lo  # far across: every joint swings to the other end
    r = rollout(
        arm, NSA(K=[1.0] * 7, kK=1.0), x0, target, 3.0, np.array([2.0, 2.0]), progress=False
    )
    np.testing.assert_array_equal(r.records["at_stop"], 0.0)


def test_initial_conditions_out_of_range_are_refused(arm):
    x = np.zeros((1, 7))
    x[0, 5] = np.deg2rad(150.0)  # elbow range is +-135 deg
    with pytest.raises(SpecError, match="elbow within") as err:
        arm.check_state(x, "initial state")
    assert "\n" not in str(err.value)
    x[0, 5] = 0.0
    x[0, 2] = np.deg2rad(185.0)
    with pytest.raises(SpecError, match="below 180 deg"):
        arm.check_state(x, "initial state")
