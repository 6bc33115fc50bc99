"""Rotations as rotation vectors, batched: quaternions (MuJoCo's w, x, y, z) and back, the
SO(3) error and the map from body angular velocity to the rotation vector's rate.

A rotation vector phi = theta n (unit axis n, angle theta in [0, pi]) stands for
R = exp([phi]). The log is taken with the quaternion's w >= 0, so theta <= pi: the
coordinates are one-to-one for theta < pi and ambiguous at theta = pi (phi and -phi are the
same half-turn), where they jump. Near phi = 0 they are smooth and phi -> R is nearly the
identity map, which is why the tailed robot uses them with the target at the origin.
"""

from __future__ import annotations

import numpy as np

SMALL = 1e-8  # below this angle (rad) the series forms are used: no 0/0


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """phi (..., 3) of unit quaternions q (..., 4), angle in [0, pi]."""
    q = np.where(q[..., :1] < 0, -q, q)  # w >= 0: the short way round
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    theta = 2.0 * np.arctan2(s, q[..., 0])
    # theta / s -> 2 / w as s -> 0
    scale = np.where(s > SMALL, theta / np.where(s > SMALL, s, 1.0), 2.0 / q[..., 0])
    return v * scale[..., None]


def rotvec_to_quat(phi: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors phi (..., 3)."""
    theta = np.linalg.norm(phi, axis=-1)
    half = theta / 2
    # sin(theta/2) / theta -> 1/2 as theta -> 0
    k = np.where(theta > SMALL, np.sin(half) / np.where(theta > SMALL, theta, 1.0), 0.5)
    return np.concatenate([np.cos(half)[..., None], phi * k[..., None]], axis=-1)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b of quaternions (..., 4)."""
    aw, av, bw, bv = a[..., :1], a[..., 1:], b[..., :1], b[..., 1:]
    return np.concatenate(
        [aw * bw - np.sum(av * bv, -1, keepdims=True), aw * bv + bw * av + np.cross(av, bv)],
        axis=-1,
    )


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
    qx = rotvec_to_quat(x)
    qx[..., 1:] *= -1.0  # the conjugate: R(x)^T
    return quat_to_rotvec(quat_mul(qx, rotvec_to_quat(np.broadcast_to(target, x.shape))))


def skew(v: np.ndarray) -> np.ndarray:
    """[v] (..., 3, 3) with [v] a = v x a."""
    z = np.zeros_like(v[..., 0])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], -1),
            np.stack([v[..., 2], z, -v[..., 0]], -1),
            np.stack([-v[..., 1], v[..., 0], z], -1),
        ],
        axis=-2,
    )


def right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    """J_r(phi)^-1 (..., 3, 3): phidot = J_r^-1 w for the body-frame angular velocity w of
    R = exp([phi]) (Rdot = R [w]). J_r^-1 = I + [phi]/2 + c [phi]^2 with
    c = 1/theta^2 - (1 + cos theta) / (2 theta sin theta): finite up to theta = pi (c -> 1/pi^2),
    infinite at theta = 2 pi, which the log (theta <= pi) never gives; c -> 1/12 at 0."""
    theta = np.linalg.norm(phi, axis=-1)
    big = theta > 1e-4
    t = np.where(big, theta, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(big, 1 / t**2 - (1 + np.cos(t)) / (2 * t * np.sin(t)), 1 / 12 + theta**2 / 720)
    c = np.where(np.isfinite(c), c, 1 / np.pi**2)  # exactly pi: the limit
    S = skew(phi)
    return np.eye(3) + 0.5 * S + c[..., None, None] * (S @ S)
