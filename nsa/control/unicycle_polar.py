"""Classic point stabilisers of unicycle-like vehicles in polar coordinates: the baselines
NSA is compared with (docs/baselines.md cites and derives them).

Both act on u = (v, omega) through the same actuators and limits as every controller. They
need the pose relative to the target, which the controller interface already carries: the
unicycle's J = [[cos h, 0], [sin h, 0], [0, 1]] gives the heading h, and e = x_d (-) x the
world-frame position error and the wrapped heading error. In the target's frame (x axis
along the target heading h_d = h + e_heading):

    rho = |e_xy|,  theta = atan2 of e_xy rotated by -h_d (the direction robot -> goal),
    phi = h - h_d = -e_heading,  alpha = theta - phi (the goal's bearing from the heading),

so rho_dot = -v cos(alpha), alpha_dot = -omega + v sin(alpha) / rho and
theta_dot = v sin(alpha) / rho. A J of another structure is refused with a ValueError (the
runner marks the run failed): the law is the unicycle's alone.

A vehicle with drift, xdot = f + J u (the underwater vehicle in a current), gets the law's
input less the drift's least-squares cancellation, u = u_law - J^+ f: the same feed-forward
every controller here carries and the runner keeps when it limits a command. It cancels the
part of f in J's range (the current along the heading); the rest (across it) is left to
the feedback, as for IKC and NSA. With f = 0 (the unicycle) the laws are as published.

At the goal the bearing theta is undefined (rho = 0), and a machine resolves its pose only
so far: below that, theta is the direction of noise. On the MuJoCo unicycle the wheels stall
a few micrometres from the goal (their servo torque at that speed error is below the rolling
resistance), theta then wanders with the contacts' compliance, and the published laws,
whose omega does not shrink with rho, follow it: the heading is kicked by tens of degrees at
random moments, and whether a run ends within the heading tolerance hinges on the last bits
of the arithmetic (docs/baselines.md, "At the goal"). So each law has a goal `resolution`:
within it the bearing is not used, the robot holds its position (v = 0) and turns to the
target heading with the law's own heading gain at theta = 0 (`turn_gain`), as implementations
of these laws on robots do. Outside it the law is the published one; `resolution = 0` is the
published law everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nsa.control.base import BaseController
from nsa.core.compiled import jit, kernel
from nsa.core.linalg import pinv_mv, wrap_angle


@jit
def polar_error(e, J):
    """(rho, alpha, theta) from e (3,) and the unicycle's J (3, 2)."""
    target_heading = math.atan2(J[1, 0], J[0, 0]) + e[2]
    cos_h, sin_h = math.cos(target_heading), math.sin(target_heading)
    gx = cos_h * e[0] + sin_h * e[1]  # the position error in the target's frame
    gy = -sin_h * e[0] + cos_h * e[1]
    theta = math.atan2(gy, gx)
    return math.hypot(gx, gy), wrap_angle(theta + e[2]), theta  # alpha = theta - phi, phi = -e_h


@jit
def polar_input(rho, e, J, f, v, omega, turn_gain, resolution, u):
    """u <- the law's (v, omega), or within `resolution` of the goal (rho below it) the turn
    in place with the law's heading gain, less the drift's cancellation J+ f (module
    docstring)."""
    if rho < resolution:
        v, omega = 0.0, turn_gain * wrap_angle(e[2])
    pinv_mv(J, f, u)
    u[0], u[1] = v - u[0], omega - u[1]


def check_unicycle_jacobian(J: np.ndarray) -> None:
    """ValueError unless every J (B, 3, 2) is the unicycle's [[cos, 0], [sin, 0], [0, 1]]."""
    c, s = J[..., 0, 0], J[..., 1, 0]
    if not (
        np.allclose(J[..., 2, :], [0.0, 1.0])
        and np.allclose(J[..., :2, 1], 0.0)
        and np.allclose(c * c + s * s, 1.0)
    ):
        raise ValueError("this law needs the unicycle's J = [[cos, 0], [sin, 0], [0, 1]]")


# A motion-capture system or a lidar-based localisation of an indoor robot resolves its
# position to about a millimetre, a tenth of the benchmarks' 1 cm tolerance.
RESOLUTION = 1e-3  # m


@dataclass(frozen=True)
class PolarLaw(BaseController):
    """A unicycle law in the polar coordinates (rho, alpha, theta), with its drift fed
    forward; within `resolution` (m) of the goal, a turn in place (module docstring)."""

    resolution: float = RESOLUTION

    def __post_init__(self):
        super().__post_init__()
        if not 0 <= self.resolution < np.inf:
            raise ValueError(f"{self.name}: resolution must be >= 0 m, got {self.resolution!r}")

    def check_dimensions(self, n, m):
        _check_unicycle(self.name, n, m)

    def command(self, e, J, f, limits=None):
        check_unicycle_jacobian(J)
        return self.polar_command(e, J, f)

    def polar_command(self, e, J, f) -> np.ndarray:
        """u (B, 2): the law's compiled kernel on its gains."""
        raise NotImplementedError


def _check_unicycle(name: str, n: int, m: int) -> None:
    if (n, m) != (3, 2):
        raise ValueError(
            f"{name} is a unicycle law: 3 states, 2 inputs; this system has {n} and {m}"
        )


@dataclass(frozen=True)
class Aicardi(PolarLaw):
    """Aicardi, Casalino, Bicchi and Balestrino (1995), with V = (lambda rho^2 + alpha^2 +
    h theta^2) / 2:

        v = k_v rho cos(alpha),
        omega = k_a alpha + k_v (cos(alpha) sin(alpha) / alpha) (alpha + h theta).

    It drives backwards wherever |alpha| > pi/2 (cos(alpha) < 0)."""

    k_v: float = 0.5
    k_a: float = 2.0
    h: float = 1.0

    name = "aicardi"

    def __post_init__(self):
        super().__post_init__()
        if not all(0 < g < np.inf for g in (self.k_v, self.k_a, self.h)):
            raise ValueError(f"{self.name}: k_v, k_a and h must be positive, got {self.params()}")

    def polar_command(self, e, J, f):
        return aicardi_command.batch(e, J, f, self.k_v, self.k_a, self.h, self.resolution)


@kernel("void(f8[:], f8[:, :], f8[:], f8, f8, f8, f8, f8[:])", "(n),(n,m),(n),(),(),(),()->(m)")
def aicardi_command(e, J, f, k_v, k_a, h, resolution, u):
    """Aicardi's (v, omega) (Aicardi.__doc__); its heading gain at theta = 0 is k_a + k_v
    (omega = k_a alpha + k_v alpha (1 + O(alpha^2)))."""
    rho, alpha, theta = polar_error(e, J)
    c = math.cos(alpha)
    sinc = math.sin(alpha) / alpha if alpha != 0.0 else 1.0
    v, omega = k_v * rho * c, k_a * alpha + k_v * c * sinc * (alpha + h * theta)
    polar_input(rho, e, J, f, v, omega, k_a + k_v, resolution, u)


@dataclass(frozen=True)
class Astolfi(PolarLaw):
    """Astolfi's discontinuous polar law (1999), in its linear form with beta = -theta:

        v = k_rho rho,   omega = k_alpha alpha + k_beta beta,

    locally exponentially stable for k_rho > 0, k_beta < 0, k_alpha > k_rho, and with alpha
    kept in (-pi/2, pi/2] ("strong stability") for k_alpha + 5/3 k_beta - 2/pi k_rho > 0,
    which is required here. Discontinuous at rho = 0, as it must be (Brockett's condition).

    With `reverse`, a goal behind the robot (|alpha| > pi/2) is reached backwards: the law is
    applied to the robot with its heading turned by pi (alpha and beta shift by pi) and v
    changes sign. The paper picks the direction once, from the initial alpha; a controller
    here is stateless and picks it at every update, which chatters on |alpha| = pi/2 (a
    start sideways to the goal flips v at every step and never moves). So it is off by
    default: forward only, which strong stability keeps consistent from any start with
    alpha in (-pi/2, pi/2], and which turns round from the others."""

    k_rho: float = 0.5
    k_alpha: float = 2.0
    k_beta: float = -0.5
    reverse: bool = False

    name = "astolfi"

    def __post_init__(self):
        super().__post_init__()
        if not (
            0 < self.k_rho < np.inf
            and -np.inf < self.k_beta < 0
            and self.k_alpha + 5.0 / 3.0 * self.k_beta - 2.0 / np.pi * self.k_rho > 0
        ):
            raise ValueError(
                f"{self.name}: need k_rho > 0, k_beta < 0 and k_alpha + 5/3 "
                f"k_beta - 2/pi k_rho > 0, got {self.params()}"
            )

    def polar_command(self, e, J, f):
        return astolfi_command.batch(
            e, J, f, self.k_rho, self.k_alpha, self.k_beta, self.reverse, self.resolution
        )


@kernel(
    "void(f8[:], f8[:, :], f8[:], f8, f8, f8, b1, f8, f8[:])", "(n),(n,m),(n),(),(),(),(),()->(m)"
)
def astolfi_command(e, J, f, k_rho, k_alpha, k_beta, reverse, resolution, u):
    """Astolfi's (v, omega) (Astolfi.__doc__), reversed behind the robot with `reverse`; its
    heading gain at theta = 0 is k_alpha (beta = -theta = 0)."""
    rho, alpha, theta = polar_error(e, J)
    beta, sign = -theta, 1.0
    if reverse and abs(alpha) > np.pi / 2:
        alpha, beta, sign = wrap_angle(alpha + np.pi), wrap_angle(beta + np.pi), -1.0
    v, omega = sign * k_rho * rho, k_alpha * alpha + k_beta * beta
    polar_input(rho, e, J, f, v, omega, k_alpha, resolution, u)
