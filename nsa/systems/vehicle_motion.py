"""The underwater vehicles' maps, written per point and compiled: the current field, the
velocity through the water, the inner loops' drive, the plant's hydrodynamic forces and
the slides turned to the heading (nsa/systems/underwater_vehicle.py says what each is
for). Each is the one form of its map; the `_rows` functions run it over a batch.

Their sums are written in the order numpy evaluated the same expressions over arrays,
so the results are those bits (scripts/fingerprints.py).
"""

from __future__ import annotations

import math

import numpy as np

from nsa.core.compiled import jit, scratch
from nsa.systems.hydrodynamics import hull_forces, row_of
from nsa.systems.planar import pose_jacobian

KINDS = ("uniform", "shear", "vortex")
UNIFORM, SHEAR, VORTEX = range(len(KINDS))


@jit
def current_point(kind, x, y, speed, direction, width, cx, cy) -> tuple[float, float]:
    """The current (world frame) at the point (x, y), of field KINDS[kind], at `speed`
    along `direction` (rad).

    uniform: speed along direction. shear: along direction, its speed rising across it
    from 0 to `speed` over about `width` (half speed on the line through the origin): w =
    speed (1 + tanh(s / width)) / 2 d, s the coordinate across d. vortex: about (cx, cy),
    counter-clockwise for speed > 0, with a Lamb-Oseen-like profile whose peak, `speed`,
    lies at radius `width`: |w| = speed (r / width) exp((1 - (r / width)^2) / 2)."""
    if kind == VORTEX:
        rx, ry = x - cx, y - cy
        rho = math.sqrt(rx * rx + ry * ry) / width
        tangential = speed * math.exp((1.0 - rho * rho) / 2) / width  # times r: (r / width) *
        return tangential * -ry, tangential * rx
    dx, dy = math.cos(direction), math.sin(direction)
    if kind == SHEAR:
        across = -dy * x + dx * y
        speed = speed * (1.0 + math.tanh(across / width)) / 2
    return speed * dx, speed * dy


@jit
def _current_rows(kind, p, speed, direction, width, center, out) -> None:
    for i in range(len(p)):
        out[i, 0], out[i, 1] = current_point(
            kind, p[i, 0], p[i, 1], speed[i], direction[i], width, center[0], center[1]
        )


def current_field(kind: str, p, speed, direction, width: float, center) -> np.ndarray:
    """The current (B, 2) at positions p (B, 2), world frame, for per-point speed and
    direction (rad): current_point at each."""
    p = np.ascontiguousarray(p, dtype=float)
    speed, direction = (
        np.broadcast_to(np.asarray(a, dtype=float), len(p)) for a in (speed, direction)
    )
    out = np.empty((len(p), 2))
    center = np.asarray(center, dtype=float)
    _current_rows(KINDS.index(kind), p, speed, direction, float(width), center, out)
    return out


# ---- the vehicle, per point --------------------------------------------------------------
# q, v: one simulation's qpos and qvel; joints, dofs: the qpos and qvel addresses of (surge,
# sway, heave, yaw), heave -1 where the model has none; c, s: cos and sin of the angle a of
# its slides' axes, (cos a, sin a) and (-sin a, cos a) (UnderwaterVehicle's "state" notes);
# water: (kind, uniform (B, 2), speed (B,), direction (B,), (width, cx, cy)), the current of
# every simulation (UnderwaterVehicle._water), `uniform` its value where it is the same
# everywhere.
@jit
def _to_world(c, s, a, b) -> tuple[float, float]:
    """The world vector of the slide components (a, b): surge and sway."""
    return c * a - s * b, s * a + c * b


@jit
def world_rows(z, surge, sway, ca, sa, out) -> None:
    """_to_world of every simulation's z[p, surge], z[p, sway] into out (B, 2)."""
    for p in range(len(z)):
        out[p, 0], out[p, 1] = _to_world(ca[p], sa[p], z[p, surge], z[p, sway])


@jit
def _current_at(p, x, y, water) -> tuple[float, float]:
    """The current at simulation p's position (x, y)."""
    kind, uniform, speed, direction, shape = water
    if kind == UNIFORM:
        return uniform[p, 0], uniform[p, 1]
    return current_point(kind, x, y, speed[p], direction[p], shape[0], shape[1], shape[2])


@jit
def _water_velocity(p, q, v, joints, dofs, c, s, water):
    """((u, v, w, r), (cp, sp, cd, sd)): the velocity through the water in the hull's axes
    (surge, sway, heave; w = 0 without a heave slide) and the yaw rate, what a DVL's water
    track and an AHRS measure; and cos and sin of the heading psi, in world axes and in the
    slides' (of psi - a). The slides' velocity turned to the hull's axes, less the current
    (horizontal) in them."""
    psi = q[joints[3]]
    cp, sp = math.cos(psi), math.sin(psi)
    cd, sd = cp * c + sp * s, sp * c - cp * s
    w0, w1 = _current_at(p, *_to_world(c, s, q[joints[0]], q[joints[1]]), water)
    a, b = v[dofs[0]], v[dofs[1]]
    u = a * cd + b * sd - (w0 * cp + w1 * sp)
    sway = b * cd - a * sd - (w1 * cp - w0 * sp)
    heave = v[dofs[2]] if dofs[2] >= 0 else 0.0
    return (u, sway, heave, v[dofs[3]]), (cp, sp, cd, sd)


@jit
def observe_rows(qpos, joints, ca, sa, water, estimate, x, J, f) -> None:
    """The pose x (B, n), (x, y[, z], heading), its J (B, n, n - 1) (planar.pose_jacobian)
    and the drift f (B, n): the current at the vehicle, or its estimate where `estimate`
    (B, 2) has rows."""
    n = x.shape[1]
    for p in range(len(qpos)):
        q = qpos[p]
        x[p, 0], x[p, 1] = _to_world(ca[p], sa[p], q[joints[0]], q[joints[1]])
        if joints[2] >= 0:
            x[p, 2] = q[joints[2]]
        x[p, n - 1] = q[joints[3]]
        pose_jacobian(x[p], J[p])
        f[p, :] = 0.0
        if len(estimate):
            f[p, 0], f[p, 1] = estimate[p, 0], estimate[p, 1]
        else:
            f[p, 0], f[p, 1] = _current_at(p, x[p, 0], x[p, 1], water)


@jit
def loop_drive_rows(qpos, qvel, joints, dofs, ca, sa, water, hull, gain, axes, noise, rates, out):
    """Each inner loop's force or moment (B, k) before the allocation: -K (the measured
    rate) - (the hull's force at the measured velocity), the loop of `axes[j]` in (u, v, w,
    r) and (X, Y, Z, N); measured is the true velocity through the water plus `noise` (B,
    len(rates)) on the entries `rates` where noise has rows."""
    vel, force = scratch(4), scratch(4)
    for p in range(len(qpos)):
        (vel[0], vel[1], vel[2], vel[3]), _ = _water_velocity(
            p, qpos[p], qvel[p], joints, dofs, ca[p], sa[p], water
        )
        if len(noise):
            for j in range(len(rates)):
                vel[rates[j]] = vel[rates[j]] + noise[p, j]
        row = row_of(hull, p)
        force[0], force[1], force[2], force[3] = hull_forces(row, vel[0], vel[1], vel[2], vel[3])
        for j in range(len(axes)):
            out[p, j] = -gain[j] * vel[axes[j]] - force[axes[j]]


@jit
def _push(p, q, v, F, joints, dofs, c, s, water, plant, added) -> None:
    """The plant's hydrodynamic forces on simulation p at its true velocity through the
    water, as generalized forces F on its slides and hinges (UnderwaterVehicle.before_step)."""
    (u, sway, heave, r), (_, _, cd, sd) = _water_velocity(p, q, v, joints, dofs, c, s, water)
    X, Y, Z, N = hull_forces(row_of(plant, p), u, sway, heave, r)
    m = row_of(added, p)
    X = X - m[0] * r * sway
    Y = Y + m[1] * r * u
    F[dofs[0]] = cd * X - sd * Y  # the hull's axes to the slides'
    F[dofs[1]] = sd * X + cd * Y
    F[dofs[3]] = N
    if dofs[2] >= 0:
        F[dofs[2]] = Z


@jit
def push_rows(qpos, qvel, qfrc, joints, dofs, ca, sa, water, plant, added) -> None:
    for p in range(len(qpos)):
        _push(p, qpos[p], qvel[p], qfrc[p], joints, dofs, ca[p], sa[p], water, plant, added)


@jit
def _align(p, psi, ca, sa, surge_axis, sway_axis) -> None:
    """Turn simulation p's slides to the heading psi: surge along it, sway across."""
    ca[p], sa[p] = math.cos(psi), math.sin(psi)
    surge_axis[p, 0], surge_axis[p, 1] = ca[p], sa[p]
    sway_axis[p, 0], sway_axis[p, 1] = -sa[p], ca[p]


@jit
def align_rows(psi, ca, sa, surge_axis, sway_axis) -> None:
    for p in range(len(psi)):
        _align(p, psi[p], ca, sa, surge_axis, sway_axis)


@jit
def before_step_rows(
    qpos, qvel, qfrc, joints, dofs, ca, sa, surge_axis, sway_axis, water, plant, added,
    estimate, gain,
) -> None:  # fmt: skip
    """UnderwaterVehicle.before_step of every simulation of a Batch: the observer's
    update (where `estimate` has rows; `gain` = dt L), the slides turned to the heading,
    positions and velocities re-expressed in them, and the hydrodynamic forces."""
    for p in range(len(qpos)):
        q, v = qpos[p], qvel[p]
        c, s = ca[p], sa[p]
        if len(estimate):
            (u, _, _, _), (cp, sp, _, _) = _water_velocity(p, q, v, joints, dofs, c, s, water)
            gx, gy = _to_world(c, s, v[dofs[0]], v[dofs[1]])  # the ground velocity
            estimate[p, 0] = estimate[p, 0] + gain * (gx - u * cp - estimate[p, 0])
            estimate[p, 1] = estimate[p, 1] + gain * (gy - u * sp - estimate[p, 1])
        _align(p, q[joints[3]], ca, sa, surge_axis, sway_axis)
        # cos and sin of d = psi - a from those of psi and a, without another trigonometric call
        cd = ca[p] * c + sa[p] * s
        sd = sa[p] * c - ca[p] * s
        for z, i, j in ((q, joints[0], joints[1]), (v, dofs[0], dofs[1])):
            a, b = z[i], z[j]
            z[i] = cd * a + sd * b
            z[j] = -sd * a + cd * b
        _push(p, q, v, qfrc[p], joints, dofs, ca[p], sa[p], water, plant, added)
