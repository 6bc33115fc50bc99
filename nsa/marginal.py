"""Which outcomes hinge on the last bits: a point's start moved far below any sensor's
resolution, in a few directions.

A point is **marginal** when its outcome (converged or not) changes under a perturbation of
its initial state by PERTURBATION of the grid's scale, in any of `k` random directions, and
**robust** otherwise. Another CPU, whose libm and SIMD paths round the last bits otherwise,
moves a trajectory by far less than that at the start, but by as much later where the
motion amplifies it (a basin's edge, a discontinuous law at the goal): an outcome that such
a perturbation flips cannot be compared across machines, and the CI regression compares the
robust ones only (tests/test_regression.py).

The directions are keyed by each point's global index in its sweep (rollout.point_normals),
so a chunked sweep perturbs every point as the whole sweep does.
"""

from __future__ import annotations

import numpy as np

from nsa.grid import Axis, Grid
from nsa.rollout import point_normals

PERTURBATION = 1e-9  # of the grid's scale, per component
SEED = 0x6D617267  # keys the directions (any fixed number; not the sensing seed)


def grid_scale(grid: Grid, names: tuple[str, ...]) -> np.ndarray:
    """Per initial-state component `names` (file units), the grid's scale: the swept
    axis's span, or a fixed value's magnitude, or 1 where that is zero."""
    out = []
    for name in names:
        v = grid.components[name]
        span = v.max - v.min if isinstance(v, Axis) else abs(float(v))
        out.append(span if span > 0 else 1.0)
    return np.array(out)


def perturbed(
    x0: np.ndarray, scale: np.ndarray, points: np.ndarray, draw: int, size: float = PERTURBATION
) -> np.ndarray:
    """x0 (B, n) moved by `size` x `scale` (n,) along a random unit direction per point,
    the `draw`-th of point `points[i]` (its global index)."""
    d = point_normals(SEED, points, draw, x0.shape[1])
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return x0 + size * scale * d
