"""Which outcomes hinge on the last bits: a point's start moved far below any sensor's
resolution, in a few directions.

A point is **marginal** when its outcome (converged or not) changes under a perturbation of
its initial state by PERTURBATION of the grid's scale (each swept axis's span; fixed
components stay as they are), in any of `k` random directions, and **robust** otherwise.
Another CPU, whose libm and SIMD paths round the last bits otherwise, moves a trajectory
by far less than that at the start, but by as much later where the motion amplifies it (a
basin's edge, a discontinuous law at the goal): an outcome that such a perturbation flips
cannot be compared across machines, and the CI regression compares the robust ones only
(tests/test_regression.py).

The directions are keyed by each point's global index in its sweep
(nsa.benchmark.sensing.point_normals, the sensor noise's generator), so a chunked sweep perturbs
every point as the whole sweep does.
"""

from __future__ import annotations

import numpy as np

from nsa.benchmark.grid import Axis, Grid
from nsa.benchmark.sensing import point_normals

PERTURBATION = 1e-9  # of the grid's scale, per component
REFERENCE_DIRECTIONS = 4  # the --marginal of the committed reference runs and CI baselines
SEED = 0x6D617267  # keys the directions (any fixed number; not the sensing seed)


def grid_scale(grid: Grid, names: tuple[str, ...]) -> np.ndarray:
    """Per initial-state component `names` (file units), the grid's scale: a swept axis's
    span, or 0 for a fixed value. A fixed value is the benchmark's exact choice (still
    water, a tail at its stop, a start at rest), kept exact, as another CPU keeps it: a
    move would take a start off it, perhaps out of what the system admits."""
    return np.array(
        [
            v.max - v.min if isinstance(v, Axis) else 0.0
            for v in (grid.components[name] for name in names)
        ]
    )


def perturbed(
    x0: np.ndarray, scale: np.ndarray, points: np.ndarray, draw: int, size: float = PERTURBATION
) -> np.ndarray:
    """x0 (B, n) moved by `size` x `scale` (n,) along a random unit direction per point in
    the scaled components, the `draw`-th of point `points[i]` (its global index)."""
    d = point_normals(SEED, points, draw, x0.shape[1]) * (scale > 0)
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    return x0 + size * scale * np.divide(d, norm, out=np.zeros_like(d), where=norm > 0)
