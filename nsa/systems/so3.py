"""Rotations as rotation vectors, batched: quaternions (MuJoCo's w, x, y, z) and back, the
SO(3) error and the map from body angular velocity to the rotation vector's rate.

A rotation vector phi = theta n (unit axis n, angle theta in [0, pi]) stands for
R = exp([phi]). The log is taken with the quaternion's w >= 0, so theta <= pi: the
coordinates are one-to-one for theta < pi and ambiguous at theta = pi (phi and -phi are the
same half-turn), where they jump. Near phi = 0 they are smooth and phi -> R is nearly the
identity map, which is why the tailed robot uses them with the target at the origin.

The conversions, the product and the error are written per point and compiled (a rollout
asks for them at every step), with numpy's arithmetic operation for operation (its sums
over a last axis of 3 in order), so that they give the numpy forms' bits.
"""

from __future__ import annotations

import numpy as np

from nsa.core.compiled import jit, kernel, scratch

SMALL = 1e-8  # below this angle (rad) the series forms are used: no 0/0


@jit
def _norm3(v) -> float:
    """|v| of a 3-vector, summed in order as numpy's norm over a last axis of 3 sums it."""
    return np.sqrt((v[0] * v[0] + v[1] * v[1]) + v[2] * v[2])


@jit
def to_rotvec(q, phi) -> None:
    """phi (3,) of the unit quaternion q (4,), angle in [0, pi]."""
    sign = -1.0 if q[0] < 0 else 1.0  # w >= 0: the short way round
    w = sign * q[0]
    v = scratch(3)
    for i in range(3):
        v[i] = sign * q[i + 1]
    s = _norm3(v)
    theta = 2.0 * np.arctan2(s, w)
    scale = theta / s if s > SMALL else 2.0 / w  # theta / s -> 2 / w as s -> 0
    for i in range(3):
        phi[i] = v[i] * scale


@jit
def _to_quat(phi, q) -> None:
    """The unit quaternion q (4,) of the rotation vector phi (3,)."""
    theta = _norm3(phi)
    half = theta / 2
    k = np.sin(half) / theta if theta > SMALL else 0.5  # sin(theta/2) / theta -> 1/2 at 0
    q[0] = np.cos(half)
    for i in range(3):
        q[i + 1] = phi[i] * k


@jit
def _mul(a, b, out) -> None:
    """out (4,) = the Hamilton product a b of quaternions (4,)."""
    out[0] = a[0] * b[0] - ((a[1] * b[1] + a[2] * b[2]) + a[3] * b[3])
    cross = (a[2] * b[3] - a[3] * b[2], a[3] * b[1] - a[1] * b[3], a[1] * b[2] - a[2] * b[1])
    for i in range(3):
        out[i + 1] = (a[0] * b[i + 1] + b[0] * a[i + 1]) + cross[i]


@jit(inline="always")
def rotate_back(quat, v, out) -> None:
    """out (3,) = R^T v, R the rotation of the unit quaternion `quat` (w, x, y, z)."""
    a, b, c, d = quat[0], quat[1], quat[2], quat[3]
    out[0] = (1 - 2 * (c * c + d * d)) * v[0] + 2 * (b * c + a * d) * v[1]
    out[0] += 2 * (b * d - a * c) * v[2]
    out[1] = 2 * (b * c - a * d) * v[0] + (1 - 2 * (b * b + d * d)) * v[1]
    out[1] += 2 * (c * d + a * b) * v[2]
    out[2] = 2 * (b * d + a * c) * v[0] + 2 * (c * d - a * b) * v[1]
    out[2] += (1 - 2 * (b * b + c * c)) * v[2]


@jit
def turn(quat, w, h, out) -> None:
    """out (4,) = the unit quaternion `quat` turned by the body rate w (3,) over h: the
    product quat exp(w h), renormalised."""
    phi, step = scratch(3), scratch(4)
    for i in range(3):
        phi[i] = w[i] * h
    _to_quat(phi, step)
    _mul(quat, step, out)
    norm = np.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    for i in range(4):
        out[i] /= norm


@kernel("void(f8[:], f8[:], f8[:])", "(n),(n)->(n)")
def _error(target, x, e):
    """log(R(x)^T R(target)) (3,) of two rotation vectors (3,) (`error`)."""
    qx, qt, q = scratch(4), scratch(4), scratch(4)
    _to_quat(x, qx)
    for i in range(1, 4):
        qx[i] *= -1.0  # the conjugate: R(x)^T
    _to_quat(target, qt)
    _mul(qx, qt, q)
    to_rotvec(q, e)


@kernel("void(f8[:], f8[:], f8[:])", "(k),(k)->(k)")
def _product(a, b, out):
    _mul(a, b, out)


@jit
def _rotvec_rows(q, phi) -> None:
    for p in range(len(q)):
        to_rotvec(q[p], phi[p])


@jit
def _quat_rows(phi, q) -> None:
    for p in range(len(phi)):
        _to_quat(phi[p], q[p])


def _rows(rows, a: np.ndarray, size: int) -> np.ndarray:
    """A compiled loop `rows` over every row of a (..., k), into (..., size)."""
    a = np.asarray(a, dtype=float)
    out = np.empty((*a.shape[:-1], size))
    rows(a.reshape(-1, a.shape[-1]), out.reshape(-1, size))
    return out


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """phi (..., 3) of unit quaternions q (..., 4), angle in [0, pi]."""
    return _rows(_rotvec_rows, q, 3)


def rotvec_to_quat(phi: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors phi (..., 3)."""
    return _rows(_quat_rows, phi, 4)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b of quaternions (..., 4)."""
    return _product.batch(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def error(target: np.ndarray, x: np.ndarray) -> np.ndarray:
    """e = log(R(x)^T R(target)) (..., 3): the rotation, in the body's axes, that takes the
    attitude x to the target. |e| is the angle between them (in [0, pi]); at target = 0,
    e = -x exactly, the difference of the coordinates."""
    return _error.batch(np.asarray(target, dtype=float), np.asarray(x, dtype=float))


AT_PI = 1 / np.pi**2  # c of right_jacobian_inv at theta = pi: the limit


@jit
def right_inv_parts(phi, S) -> float:
    """[phi] into S (3, 3), and c of J_r(phi)^-1 = I + [phi]/2 + c [phi]^2 (right_jacobian_inv)
    for one rotation vector phi (3,)."""
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -phi[2], phi[1]
    S[1, 0], S[1, 1], S[1, 2] = phi[2], 0.0, -phi[0]
    S[2, 0], S[2, 1], S[2, 2] = -phi[1], phi[0], 0.0
    theta = _norm3(phi)
    if theta > 1e-4:
        c = 1 / (theta * theta) - (1 + np.cos(theta)) / (2 * theta * np.sin(theta))
    else:
        c = 1 / 12 + theta * theta / 720
    return c if np.isfinite(c) else AT_PI


@jit
def _right_inv_parts_rows(phi, S, c) -> None:
    for p in range(len(phi)):
        c[p] = right_inv_parts(phi[p], S[p])


def right_jacobian_inv_of(S: np.ndarray, c: np.ndarray) -> np.ndarray:
    """J_r^-1 (..., 3, 3) = I + S/2 + c S^2 from right_inv_parts' S (..., 3, 3) and c (...,).
    The product S S is numpy's (BLAS), not written per point: a loop sums its three terms
    otherwise than BLAS does, and moves every result of the floating systems at rounding
    level."""
    return np.eye(3) + 0.5 * S + c[..., None, None] * (S @ S)


def right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    """J_r(phi)^-1 (..., 3, 3): phidot = J_r^-1 w for the body-frame angular velocity w of
    R = exp([phi]) (Rdot = R [w]). J_r^-1 = I + [phi]/2 + c [phi]^2 with
    c = 1/theta^2 - (1 + cos theta) / (2 theta sin theta): finite up to theta = pi (c -> 1/pi^2),
    infinite at theta = 2 pi, which the log (theta <= pi) never gives; c -> 1/12 at 0."""
    phi = np.asarray(phi, dtype=float)
    flat = np.ascontiguousarray(phi.reshape(-1, 3))
    S, c = np.empty((len(flat), 3, 3)), np.empty(len(flat))
    _right_inv_parts_rows(flat, S, c)
    return right_jacobian_inv_of(S.reshape(*phi.shape[:-1], 3, 3), c.reshape(phi.shape[:-1]))
