"""Kinematic twins: `xdot = J(x) u` integrated directly, without MuJoCo.

For systems whose J depends on the state alone (`System.jacobian`), this isolates a
controller from the physics: the same command on the ideal model. Tests and the design
study use it; the benchmark never does.
"""

from __future__ import annotations

import numpy as np

from nsa.systems import System


def simulate(
    system: System,
    command,
    x0: np.ndarray,
    target: np.ndarray,
    horizon: float,
    dt: float | None = None,
) -> np.ndarray:
    """Euler-integrate the driftless kinematics under u = command(e, J, f); final states."""
    dt = system.dt if dt is None else dt
    x = np.array(x0, dtype=float)
    for _ in range(round(horizon / dt)):
        J = system.jacobian(x)
        u = command(system.error(target, x), J, np.zeros_like(x))
        x += dt * np.einsum("bij,bj->bi", J, u)
    return x


def converged(
    system: System, target: np.ndarray, x: np.ndarray, tolerance: np.ndarray
) -> np.ndarray:
    """Whether each final state is within every measure's tolerance."""
    return (system.measure(system.error(target, x)) < tolerance).all(axis=-1)
