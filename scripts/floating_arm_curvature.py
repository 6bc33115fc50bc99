"""Which planes NSA's 7-D cross product should circle in, for the floating arm: the sign
rule of docs/method.md ("The floating arm (Example 1)") evaluated on the model.

    python scripts/floating_arm_curvature.py

About the null direction t the term moves the range part X of the state along t x X
(a loop in the plane (X, t x X)); such a loop moves the state along t by its area times
q(X) = Omega(X, t x X), Omega(v1, v2) = (J+ v1)^T C (J+ v2), C_ij = t^T [g_i, g_j] the
Lie brackets of J's columns (central differences of J from MuJoCo). The null error
shrinks for t oriented towards lambda where q > 0 and away where q < 0, so a fixed
orientation needs q of one sign over the range. Prints, for the state's own order and
for every relabelling that puts (rx, ry, rz) on the octonion line (0, 1, 3), the share
of random unit range directions with q > 0 (mean over 14 states, and the worst state).
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from nsa.core.linalg import OCTONION, left_pinv, null_direction
from nsa.systems import get_system
from nsa.systems.base import OneData

SYSTEM = get_system("floating_arm")()
DATA = mujoco.MjData(SYSTEM.model)


def jacobian(x: np.ndarray) -> np.ndarray:
    SYSTEM.set_state(OneData(DATA), x[None])
    mujoco.mj_forward(SYSTEM.model, DATA)
    return SYSTEM.observe(OneData(DATA)).J[0]


def curvature(x: np.ndarray, h: float = 1e-5):
    """J, t and C_ij = t^T [g_i, g_j], [g_a, g_b] = Dg_b g_a - Dg_a g_b."""
    J = jacobian(x)
    dJ = np.stack([(jacobian(x + h * e) - jacobian(x - h * e)) / (2 * h) for e in np.eye(7)], 1)
    t = null_direction.batch(J[None])[0]
    bracket = np.einsum("kja,jb->kab", dJ, J) - np.einsum("kjb,ja->kab", dJ, J)
    return J, t, np.einsum("k,kab->ab", t, bracket).T  # C[a, b] = t^T [g_a, g_b]


def q_matrix(J, t, C, table) -> np.ndarray:
    """q(v) = v^T Q v over an orthonormal basis of range(J)."""
    Jp = left_pinv.batch(J[None])[0]
    U = np.linalg.svd(J @ Jp)[0][:, :6]
    L = np.einsum("i,ijk->kj", t, table)  # L v = t x v
    Q = (Jp @ U).T @ C @ (Jp @ U) @ (U.T @ L @ U)
    return (Q + Q.T) / 2


def main() -> None:
    rng = np.random.default_rng(0)
    starts = [
        [*r, y, 20, e, -20]
        for r in itertools.product([-30, 0, 30], repeat=3)
        for y, e in itertools.product([-45, 45], [-60, 60])
    ]
    starts = [starts[i] for i in rng.choice(len(starts), 12, replace=False)]
    starts += [[0] * 7, [0, 0, 20, 10, 5, 10, -5]]
    cases = [curvature(np.deg2rad(np.asarray(s, float))) for s in starts]
    V = rng.normal(size=(4000, 6))
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    orders = {"state order": tuple(range(7))}
    for arm in itertools.permutations([2, 4, 5, 6]):
        orders[f"slots {[0, 1, 3, *arm]}"] = (0, 1, 3, *arm)
    rows = []
    for name, slots in orders.items():
        p = np.asarray(slots)
        table = OCTONION[np.ix_(p, p, p)]
        share = [
            (np.einsum("vi,ij,vj->v", V, q_matrix(J, t, C, table), V) > 0).mean()
            for J, t, C in cases
        ]
        rows.append((min(share), float(np.mean(share)), name))
    print("worst state | mean | cross_slots (q > 0: towards converges)")
    for worst, mean, name in sorted(rows, reverse=True)[:5] + [
        r for r in rows if r[2] == "state order"
    ]:
        print(f"{worst:.2f} | {mean:.2f} | {name}")


if __name__ == "__main__":
    main()
