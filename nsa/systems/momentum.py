"""Angular momentum of a free-floating robot about its centre of mass, batched.

For every simulation of a `mujoco.batch.Batch`, the total angular momentum of the robot's
tree about its centre of mass is linear in the joint velocities, L = A(q) qvel, with A a
3 x nv matrix. It is assembled here from MuJoCo's own com-based quantities, which the batch
exposes as (B, ...) arrays (it has no mj_angmomMat and no mass matrix):

* `cdof` (B, nv, 6): each dof's motion axis as a spatial motion vector [rotation; translation]
  in world axes, the translation being that of the point `subtree_com[body_rootid]`, the COM
  of the dof's tree (mju_dofCom in engine_util_spatial.c).
* `cinert` (B, nbody, 10): each body's spatial inertia about that same point, in world axes:
  [Ixx Iyy Izz Ixy Ixz Iyz, m dx, m dy, m dz, m] with d = body COM - tree COM
  (mju_inertCom; tests/test_momentum.py checks the layout against mj_angmomMat).

A body's spatial momentum about the tree COM c is I_b v_b, with v_b the sum of cdof over the
dofs that move it (its own and its ancestors'); its angular part is I_rot w + (m d) x v.
Summing over the tree's bodies gives L about c, in world axes.

Columns of A, by joint type: a hinge (rad/s) and a slide (m/s) give one column each; a free
joint gives six. MuJoCo's free-joint qvel is [v, w]: v, the velocity of the body origin in
world axes; w, the angular velocity in the *body* frame (cdof's rotational axes for a free
joint are the columns of xmat). The three linear columns of A are zero: a common velocity v
of every body adds sum_b m_b (x_b - c) x v = 0 to L about the COM c, since sum m_b (x_b - c) = 0.
So about the COM, angular momentum does not depend on the linear velocity of the base, and
L = A_w w + A_s qdot_s, with A_w = I_c(q) R (3 x 3: the locked robot's inertia about c, world
axes, times the body rotation) and A_s the columns of the shape dofs (leg, tail). A_w is
invertible (I_c is positive definite), so

    w = A_w^{-1} (L0 - A_s qdot_s),        body frame,

and with L0 = 0 (released without spin) w = J qdot_s, J = -A_w^{-1} A_s. A_w^{-1} A_s is the
same in any world frame (R cancels): J depends on the shape alone, not on the body's attitude.

Freshness. cdof, cinert and subtree_com are position-stage fields (mj_comPos). As with
mj_step, after a plain `Batch.step()` the derived fields are those of the last evaluation
inside the step: the state *before* it with Euler/implicitfast, and with RK4 (the tailed
robot's integrator) the last Runge-Kutta stage, an intermediate state. The caller must step
with `batch.step(stage=mujoco.mjtStage.mjSTAGE_POS)` (or VEL), or call
`batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)` after writing the state, for A to belong
to the current qpos. Also, a derived field bound between calls reads zero until the next call:
bind them (`bind_fields`) before the first call whose results are used.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from nsa.core.compiled import jit, scratch
from nsa.core.linalg import solve
from nsa.systems import so3

FIELDS = ("cdof", "cinert")
EMPTY_CINERT = (
    "cinert is empty: bind the fields (bind_fields) and run the position stage "
    "(batch.forward(stage=mjSTAGE_POS) or batch.step(stage=mjSTAGE_POS)) first"
)


def bind_fields(batch) -> None:
    """Register the fields this module reads, so the batch's next call fills them."""
    for name in FIELDS:
        batch.bind(name)


@dataclass(frozen=True)
class MomentumLayout:
    """Which bodies and dofs make up one robot (a kinematic tree) of a model.

    root: the tree's root body, on a free joint. bodies: the tree's bodies, parents
    before children (MuJoCo's order). parent: each body's parent as a position in
    `bodies` (-1 for the root). free: the free joint's 6 dofs (linear, then angular).
    shape: every other dof of the tree, in dof order. tree_dofs: all the tree's dofs, in
    dof order, and dof_body: each one's body as a position in `bodies`.
    """

    root: int
    bodies: np.ndarray
    parent: np.ndarray
    free: np.ndarray
    shape: np.ndarray
    tree_dofs: np.ndarray
    dof_body: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel, root: str | int) -> MomentumLayout:
        root_id = model.body(root).id
        if model.body_rootid[root_id] != root_id:
            raise ValueError(f"body {root!r} is not the root of a tree")
        jnt = model.body_jntadr[root_id]
        if model.body_jntnum[root_id] < 1 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body {root!r} has no free joint first")
        bodies = np.flatnonzero(model.body_rootid == root_id)
        dofs = np.flatnonzero(model.body_rootid[model.dof_bodyid] == root_id)
        free = np.arange(model.jnt_dofadr[jnt], model.jnt_dofadr[jnt] + 6)
        shape = np.setdiff1d(dofs, free)
        where = {int(b): k for k, b in enumerate(bodies)}
        parent = np.array([where.get(int(model.body_parentid[b]), -1) for b in bodies])
        if parent[0] != -1 or (parent[1:] >= np.arange(1, len(bodies))).any():
            raise ValueError(f"the bodies of {root!r} are not ordered parents first")
        dof_body = np.array([where[int(model.dof_bodyid[d])] for d in dofs])
        return cls(root_id, bodies, parent, free, shape, dofs, dof_body)

    def body_of(self, dofs: np.ndarray) -> np.ndarray:
        """The body of each of the tree's `dofs`, as positions in `bodies`."""
        return self.dof_body[np.searchsorted(self.tree_dofs, dofs)]

    def dofs(self, model: mujoco.MjModel, joints) -> np.ndarray:
        """The dof indices of the named (1-dof) joints, as positions in `shape`."""
        adr = [int(model.joint(j).dofadr[0]) for j in joints]
        where = {int(d): k for k, d in enumerate(self.shape)}
        return np.array([where[a] for a in adr])


def angular_momentum_matrix(
    layout: MomentumLayout, cdof: np.ndarray, cinert: np.ndarray, dofs: np.ndarray | None = None
) -> np.ndarray:
    """A (B, 3, nv): angular momentum about the tree's COM, world axes, per unit qvel.

    cdof (B, nv, 6) and cinert (B, nbody, 10) as MuJoCo computes them at the position stage.
    `dofs`: the columns to fill, of the tree's (default all of them); the others are zero.
    A dof moves its body and the body's descendants, so its column is the momentum of
    their summed (composite) inertia moving along the dof's axis: every cinert of the
    tree is about the same point, the tree's COM, so the inertias add as they are.
    """
    dofs = layout.tree_dofs if dofs is None else np.asarray(dofs)
    body = layout.body_of(dofs)
    A = np.zeros((len(cdof), 3, cdof.shape[1]))
    cdof, cinert = np.ascontiguousarray(cdof), np.ascontiguousarray(cinert)
    _momentum_columns(cdof, cinert, layout.bodies, layout.parent, dofs, body, A)
    return A


@jit
def _momentum_point(cdof, cinert, bodies, parent, dofs, body, comp, A) -> None:
    """One point's columns of A, A[:, j] for dof dofs[j], into A (3, len(dofs)), from its
    cdof (nv, 6) and cinert (nbody, 10); comp (nbody, 10) is scratch. The tree's composite
    inertias, children into parents (bodies are listed parents first), then column j is
    I_rot w + c x v of body[j]'s composite inertia I = [Ixx Iyy Izz Ixy Ixz Iyz, cx cy cz,
    m] (c = m d) moving along that dof's axis [w; v] (mju_mulInertVec)."""
    nb = len(bodies)
    for k in range(nb):
        for e in range(10):
            comp[k, e] = cinert[bodies[k], e]
    for k in range(nb - 1, 0, -1):
        for e in range(10):
            comp[parent[k], e] += comp[k, e]
    for j in range(len(dofs)):
        b, d = body[j], dofs[j]  # indexed, not sliced: a view per column costs more
        i0, i1, i2, i3, i4 = comp[b, 0], comp[b, 1], comp[b, 2], comp[b, 3], comp[b, 4]
        i5, i6, i7, i8 = comp[b, 5], comp[b, 6], comp[b, 7], comp[b, 8]
        w0, w1, w2 = cdof[d, 0], cdof[d, 1], cdof[d, 2]
        v0, v1, v2 = cdof[d, 3], cdof[d, 4], cdof[d, 5]
        A[0, j] = i0 * w0 + i3 * w1 + i4 * w2 + (i7 * v2 - i8 * v1)
        A[1, j] = i3 * w0 + i1 * w1 + i5 * w2 + (i8 * v0 - i6 * v2)
        A[2, j] = i4 * w0 + i5 * w1 + i2 * w2 + (i6 * v1 - i7 * v0)


@jit
def _momentum_columns(cdof, cinert, bodies, parent, dofs, body, A) -> None:
    """_momentum_point of every point, its columns placed at their dofs of A (B, 3, nv).
    One compiled loop over the points: in numpy the same arithmetic is some fifty calls on
    (B,) columns, 1.1 ms a step for 2,000 floating arms."""
    comp = np.empty((len(bodies), 10))
    columns = np.empty((3, len(dofs)))
    for p in range(cdof.shape[0]):
        _momentum_point(cdof[p], cinert[p], bodies, parent, dofs, body, comp, columns)
        for j in range(len(dofs)):
            for i in range(3):
                A[p, i, dofs[j]] = columns[i, j]


def momentum_map(batch, layout: MomentumLayout) -> tuple[np.ndarray, np.ndarray]:
    """(A_w (B, 3, 3), A_s (B, 3, ns)) from the batch's current position-stage fields.

    L = A_w w + A_s qdot_s about the robot's COM in world axes; w is the body-frame angular
    velocity (qvel of the free joint's angular dofs), qdot_s the shape dofs' qvel. The batch
    must have run the position stage at the current state (module docstring).
    """
    cdof, cinert = batch.cdof, batch.cinert
    if not np.all(cinert[:, layout.root, 9] > 0):
        raise RuntimeError(EMPTY_CINERT)
    # the free joint's linear columns are zero about the COM (module docstring): skipped
    A = angular_momentum_matrix(layout, cdof, cinert, np.r_[layout.free[3:], layout.shape])
    return A[:, :, layout.free[3:]], A[:, :, layout.shape]


def body_rate(
    A_w: np.ndarray, A_s: np.ndarray, qdot_s: np.ndarray, L0: np.ndarray | None = None
) -> np.ndarray:
    """Body-frame angular velocity (B, 3) that keeps the angular momentum at L0 (B, 3), world.

    w = A_w^{-1} (L0 - A_s qdot_s); L0 = None means zero momentum.
    """
    rhs = -np.einsum("bij,bj->bi", A_s, qdot_s)
    if L0 is not None:
        rhs = rhs + L0
    return solve.batch(A_w, rhs[..., None])[..., 0]


def body_rate_jacobian(
    A_w: np.ndarray, A_s: np.ndarray, cols: np.ndarray | None = None
) -> np.ndarray:
    """J (B, 3, k) = -A_w^{-1} A_s[:, :, cols]: body-frame angular velocity per unit rate of
    the chosen shape dofs (e.g. the tail's two, `MomentumLayout.dofs`) at zero momentum."""
    if cols is not None:
        A_s = A_s[:, :, cols]
    return -solve.batch(A_w, A_s)


@jit
def _attitude_rows(qpos, quat_at, cdof, cinert, root, bodies, parent, dofs, body, phi, Jb, S, c):
    """FreeAttitude.observe's per-point part, of every point: phi (B, 3) of the root's
    quaternion qpos[p, quat_at : quat_at + 4]; J_b (B, 3, k) = -A_w^-1 A_s, from the
    momentum columns `dofs` (the free joint's three angular ones, then the k steering
    joints'); and so3.right_inv_parts of phi, S (B, 3, 3) and c (B,). False, at once, where
    a point's cinert is empty (momentum_map's check)."""
    k = Jb.shape[2]
    comp = np.empty((len(bodies), 10))
    A, A_w, A_s, X = scratch((3, 3 + k)), scratch((3, 3)), scratch((3, k)), scratch((3, k))
    for p in range(len(qpos)):
        if not cinert[p, root, 9] > 0:
            return False
        so3.to_rotvec(qpos[p, quat_at : quat_at + 4], phi[p])
        _momentum_point(cdof[p], cinert[p], bodies, parent, dofs, body, comp, A)
        A_w[:], A_s[:] = A[:, :3], A[:, 3:]
        solve(A_w, A_s, X)
        for i in range(3):
            for j in range(k):
                Jb[p, i, j] = -X[i, j]
        c[p] = so3.right_inv_parts(phi[p], S[p])
    return True


@dataclass(frozen=True)
class FreeAttitude:
    """A free-floating robot's attitude, steered by its joints through angular momentum: the
    root's rotation vector phi, and phidot = J qdot + f with J = J_r^-1(phi) J_b (J_b =
    -A_w^-1 A_s over the steering joints, body frame) and f = J_r^-1(phi) (w - J_b qdot),
    the body rate the joints do not make (momentum carried, other joints' motion). What the
    tailed robot and the floating arm share."""

    layout: MomentumLayout
    cols: np.ndarray  # the steering joints' columns of A_s
    dofs: np.ndarray  # their qvel addresses
    qpos: np.ndarray  # and their qpos addresses
    qpos_root: int  # the free joint's qpos and qvel addresses
    dof_root: int

    @classmethod
    def of(cls, model: mujoco.MjModel, base: str, root: str, joints) -> FreeAttitude:
        """For body `base` on free joint `root`, steered by the named 1-dof `joints`."""
        layout = MomentumLayout.of(model, base)
        free = model.joint(root)
        return cls(
            layout,
            layout.dofs(model, joints),
            np.array([int(model.joint(j).dofadr[0]) for j in joints]),
            np.array([int(model.joint(j).qposadr[0]) for j in joints]),
            int(free.qposadr[0]),
            int(free.dofadr[0]),
        )

    def body_maps(self, batch) -> tuple[np.ndarray, np.ndarray]:
        """(J_b (B, 3, k), A_w^-1 (B, 3, 3)) at the batch's current position stage: the body
        rate per unit rate of the steering joints, and per unit angular momentum (world
        axes; with the body level, A_w = I_c, so A_w^-1 is I_c^-1 in body axes)."""
        A_w, A_s = momentum_map(batch, self.layout)
        return body_rate_jacobian(A_w, A_s, self.cols), np.linalg.inv(A_w)

    def observe(self, sim) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi (B, 3), J (B, 3, k), f (B, 3)) at the batch's current position stage. The
        products with J_r^-1 and J_b are numpy's (BLAS and einsum): a loop sums their
        terms otherwise, and would move every result of the floating systems at rounding
        level (so3.right_jacobian_inv_of)."""
        qpos, qvel, layout = sim.qpos, sim.qvel, self.layout
        B, k = len(qpos), len(self.cols)
        phi, Jb, S, c = np.empty((B, 3)), np.empty((B, 3, k)), np.empty((B, 3, 3)), np.empty(B)
        if not _attitude_rows(
            qpos, self.qpos_root + 3, sim.cdof, sim.cinert, layout.root, layout.bodies,
            layout.parent, self._columns, self._column_bodies, phi, Jb, S, c,
        ):  # fmt: skip
            raise RuntimeError(EMPTY_CINERT)
        w = qvel[:, self.dof_root + 3 : self.dof_root + 6]  # body frame (MuJoCo's free joint)
        drift = w - np.einsum("bij,bj->bi", Jb, qvel[:, self.dofs])
        Jri = so3.right_jacobian_inv_of(S, c)
        return phi, Jri @ Jb, np.einsum("bij,bj->bi", Jri, drift)

    @functools.cached_property
    def _columns(self) -> np.ndarray:
        """The momentum columns observe reads: the free joint's angular dofs, then the
        steering joints'."""
        return np.r_[self.layout.free[3:], self.layout.shape[self.cols]]

    @functools.cached_property
    def _column_bodies(self) -> np.ndarray:
        return self.layout.body_of(self._columns)
