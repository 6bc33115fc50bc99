"""Null-space avoidance (NSA): IKC plus a term that keeps lambda out of the null space of J+.

    u = J+ (kK lambda + kN gamma w - f),    w = (lambda x t) / |lambda x t|,
    gamma = |lambda| sat(t^T lambda / (delta |lambda|)),    sat = clip to [-1, 1].

t is the unit null direction of J+. w is orthogonal to lambda and to t, so it lies in
range(J) and the NSA term does no work on V = e^T K e / 2: with P = J J+,

    Vdot = -kK |P lambda|^2 - (t^T lambda)(t^T f),

the same as IKC's. The last term is the drift's component in the null space, which no
input can cancel; it vanishes without drift or with a drift in range(J). The factor
sat(.) orients t towards lambda (flipping t flips both it and w, so the command does not
depend on the sign the SVD gives t) and fades the term out, continuously, where lambda has
no null component and IKC alone makes progress. docs/method.md derives these choices; the
tests check them.

Beyond 3-D and 7-D, where no cross product exists, w = s S lambda / |S lambda| with the
skew S = J Omega J^T, Omega a fixed skew matrix on the input space built from pairs of
inputs and s = sign det[J | t]: S lambda lies in range(J) and is orthogonal to lambda, so
Vdot is again IKC's, and in 3-D it is the cross product's direction exactly
(docs/method.md, "NSA beyond 3-D").
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from nsa.control.base import Controller
from nsa.core.compiled import jit, kernel, scratch
from nsa.core.linalg import (
    OCTONION,
    cross,
    cross_product_table,
    det_with,
    inner,
    largest_column,
    matvec,
    null_direction,
    pinv_mv,
    range_projector,
    tmatvec,
)

# The escape cone must stay narrow: inside it the orientation of t towards lambda, which
# the design study shows is what converges, is not applied (docs/method.md).
MAX_SWITCH_ANGLE = 0.1  # rad


@functools.lru_cache(maxsize=16)
def cross_table(n: int, slots: tuple[int, ...] | None = None) -> np.ndarray:
    """The structure constants (n, n, n) of the cross product in n = 3 or 7 dimensions; in
    7-D with `slots`, the product with state component i in the octonion slot slots[i]:
    a x' b = Pi^-1 (Pi a x Pi b), Pi the permutation, so an orthogonal change of basis
    keeps every defining property (orthogonal to both factors, |a x' b| = |a| |b| sin).

    Unlike the 3-D one, the 7-D cross product depends on the basis: about a null
    direction t it pairs the other six components in three planes (t x e_i = +-e_j), and
    NSA's term circles the error in the plane of its own pair. Which state components are
    paired is thus a choice, per system: the pairs whose Lie bracket moves the state along
    t with one sign (docs/method.md, "The floating arm")."""
    if slots is None:
        return cross_product_table(n)
    if sorted(slots) != list(range(7)):
        raise ValueError(f"cross_slots must order the 7 slots 0..6, got {list(slots)}")
    p = np.asarray(slots)
    table = OCTONION[np.ix_(p, p, p)]
    table.setflags(write=False)
    return table


FORMS = ("auto", "cross", "skew")


def resolve_form(form: str, n: int) -> str:
    """ "cross" or "skew" for an n-state system: "auto" takes the cross product where one
    exists (n = 3, 7) and the skew-symmetric form everywhere else."""
    if form == "auto":
        return "cross" if n in (3, 7) else "skew"
    if form == "cross" and n not in (3, 7):
        raise ValueError(f"a cross product exists in 3-D and 7-D only; this state is {n}-D")
    return form


def default_pairs(m: int) -> tuple[tuple[int, int], ...]:
    """Consecutive input pairs (0, 1), (2, 3), ...: for even m every input is paired and
    Omega is invertible; for odd m the last input is left out (it spans ker Omega)."""
    return tuple((i, i + 1) for i in range(0, m - 1, 2))


def check_pairs(pairs, m: int) -> None:
    """ValueError unless `pairs` are disjoint pairs of distinct inputs among m."""
    flat = [i for p in pairs for i in p]
    if not pairs or len(set(flat)) != len(flat) or not all(0 <= i < m for i in flat):
        raise ValueError(
            f"skew_pairs must be disjoint pairs of distinct inputs 0..{m - 1}, got "
            f"{[list(p) for p in pairs]}"
        )


def skew_input_form(pairs, m: int) -> np.ndarray:
    """Omega (m, m), skew: for each pair (i, j), Omega[i, j] = sigma, Omega[j, i] = -sigma,
    sigma the sign of the permutation that lists the paired inputs first, pair by pair,
    then the rest in order.

    With sigma, s S lambda (s = sign det[J | t]) is the term read in the frame (g_i, g_j,
    ..., t), as the 3-D cross product reads it in (g1, g2, t): a single pair written (j, i),
    pairs listed in another order, or an unpaired input between the paired ones leave it
    unchanged. Without sigma, the heave vehicle's pair (surge, yaw) around heave would
    circle the other way round from the unicycle's, which does not converge (the
    orientation study, docs/method.md). The senses of several pairs relative to each other
    are the pairs' own (turning one round changes S).
    """
    order = [i for p in pairs for i in p]
    order += [i for i in range(m) if i not in order]
    sigma = float(np.linalg.det(np.eye(m)[order]))  # +-1: the permutation's sign
    omega = np.zeros((m, m))
    for i, j in pairs:
        omega[i, j], omega[j, i] = sigma, -sigma
    return omega


# The orientation of t: towards lambda (t^T lambda >= 0, the unicycle's) or away from it.
# Which one converges is a property of the system, the sign of the curvature of J along t
# (docs/method.md, "The orientation of t"), not a free gain.
ORIENTATIONS = {"towards": 1.0, "away": -1.0}


# Below this fraction of |J|^2 |lambda|, S lambda is taken as zero: J^T lambda lies in
# ker(Omega) up to rounding, and its direction would be noise.
SKEW_FLAT = 1e-12
# Below this fraction of |P lambda|, Q P lambda is rounding (P lambda all along the unpaired
# inputs): its direction is noise, outside range(Q).
PAIRED_FLAT = 1e-12


@kernel("void(f8[:], f8[:], f8[:, :], f8[:, :], f8[:])", "(n),(n),(n,m),(m,m)->(n)")
def skew_direction(lam, t, J, omega, d):
    """s S lambda (n,) with S = J Omega J^T, s = sign det[J | t].

    S is skew, so lambda^T S lambda = 0, and its range lies in range(J), so J J+ S = S: the
    term does no work on V in any dimension. For n = 3 and Omega = [[0, 1], [-1, 0]],
    S lambda = lambda x (g1 x g2) = det[J | t] lambda x t: normalised and times s it is
    (lambda x t) / |lambda x t| exactly. s makes the direction flip with t as lambda x t
    does, so that the orientation factor keeps the command independent of t's sign.
    """
    m = J.shape[1]
    det, g, h = scratch(1), scratch(m), scratch(m)
    det_with(J, t, det)
    tmatvec(J, lam, g)  # J^T lambda
    matvec(omega, g, h)
    matvec(J, h, d)
    for i in range(len(d)):
        d[i] *= np.sign(det[0])


@jit
def paired(omega, i):
    """Whether Omega pairs input i (its column is not zero: i is outside ker Omega)."""
    for r in range(omega.shape[0]):
        if omega[r, i] != 0.0:
            return True
    return False


@jit
def paired_count(omega):
    """How many inputs Omega pairs."""
    count = 0
    for i in range(omega.shape[1]):
        count += paired(omega, i)
    return count


@jit
def paired_columns(J, omega, Jp):
    """Jp (n, k) <- J's columns of the k inputs Omega pairs, in order."""
    c = 0
    for i in range(J.shape[1]):
        if paired(omega, i):
            Jp[:, c] = J[:, i]
            c += 1


@kernel("void(f8[:, :], f8[:, :], f8[:, :])", "(n,m),(m,m)->(n,n)")
def paired_projector(J, omega, Q):
    """Q (n, n), the projector onto range(S) = J range(Omega), the span of J's columns for
    the paired inputs."""
    Jp = scratch((J.shape[0], paired_count(omega)))
    paired_columns(J, omega, Jp)
    range_projector(Jp, Q)


@jit
def escape_direction(P, lam_range, out):
    """out (n,) <- a unit vector in range(P) and orthogonal to lam_range = P lambda, for the escape
    switch: the largest column of P less the line of P lambda, so `lambda^T P w = 0` holds
    exactly, inside the whole escape cone and not only at lambda || t. It comes from
    projectors alone, so no SVD sign enters it. P is the projector onto range(J), or, for
    the skew form with unpaired inputs, onto range(S) inside it (`paired_projector`), whose
    columns are orthogonal to P lambda too, so that the escape moves lambda where S acts."""
    n = len(lam_range)
    size = np.sqrt(inner(lam_range, lam_range))
    p, M = scratch(n), scratch((n, n))  # p: the unit P lambda (zero where there is none)
    for i in range(n):
        p[i] = lam_range[i] / size if size > 0.0 else 0.0
    for i in range(n):
        for j in range(n):
            M[i, j] = P[i, j] - p[i] * p[j]
    largest_column(M, out)


@kernel(
    "void(f8[:], f8[:], f8[:, :], f8, f8, f8, f8[:, :], f8[:, :, :], b1, f8[:])",
    "(n),(n),(n,m),(),(),(),(m,m),(n,n,n),()->(n)",
)
def avoidance_term(lam, t, J, orient_band, switch_angle, orientation, omega, table, skew, w):
    """gamma w (n,), the NSA term before J+, for lambda and the unit null direction t of J+,
    t oriented towards lambda (orientation = 1) or away from it (-1):

        gamma w = |lambda| sat(t^T lambda / (delta |lambda|)) d / |d|,

    d = lambda x t (`cross` with the structure constants `table`), or with `skew` the skew
    form s S lambda (`skew_direction`; the same in 3-D).

    Where lambda is within `switch_angle` of the null line, |P lambda| <= sin(a) |lambda|
    (so lambda x t, of norm |P lambda|, nearly vanishes and d is ill-defined), w switches
    to `escape_direction`, of lambda's size. The test is written through P lambda, which
    exists in every dimension; |lambda x t| = |P lambda| in 3-D.

    Where Omega has a kernel (odd m), S lambda vanishes wherever only the unpaired inputs
    see lambda: Q lambda = 0, Q the projector onto range(S). If lambda has a null part
    there, this set is a trap of its own, invariant under IKC when the unpaired inputs are
    decoupled (heave), and approached only asymptotically: the trap test is then written
    through Q lambda, |Q lambda| <= sin(a) |(Q lambda, t^T lambda)|, the paired inputs'
    own null line, and the escape (of that size) acts there. Where lambda has neither a
    null part nor a paired one the term is zero: IKC gives Vdot = -kK |P lambda|^2 < 0.
    For even m, Q = P and all this is the test above.
    """
    n = len(lam)
    along = inner(t, lam)
    lam_range = scratch(n)  # P lambda, since I - P = t t^T
    for i in range(n):
        lam_range[i] = lam[i] - along * t[i]
    range_norm = np.sqrt(inner(lam_range, lam_range))
    lam_norm = np.sqrt(inner(lam, lam))
    k = paired_count(omega) if skew else J.shape[1]
    unpaired = k < J.shape[1]  # ker Omega
    Jp, v, solved = scratch((n, k)), scratch(k), scratch(k)
    if unpaired:  # the part of lambda in range(S), and with its null part
        paired_columns(J, omega, Jp)
        tmatvec(Jp, lam, v)
        pinv_mv(Jp, lam, solved)  # (J_p^T J_p)^-1 v
        pair_norm = np.sqrt(max(inner(v, solved), 0.0))  # |Q lambda|
        reach = np.hypot(pair_norm, along)
    else:
        pair_norm, reach = range_norm, lam_norm
    if pair_norm <= np.sin(switch_angle) * reach:  # trapped: the escape
        P, q = scratch((n, n)), scratch(n)
        if unpaired:
            range_projector(Jp, P)  # Q; and q = Q P lambda, unless it is rounding
            matvec(P, lam_range, q)
            keep = np.sqrt(inner(q, q)) > PAIRED_FLAT * range_norm
            for i in range(n):
                lam_range[i] = q[i] if keep else 0.0
        else:
            range_projector(J, P)
        escape_direction(P, lam_range, w)
        for i in range(n):
            w[i] *= reach  # at the goal, or no null part: zero
        return
    orient = orientation * min(max(along / (orient_band * lam_norm), -1.0), 1.0)
    d = scratch(n)
    if skew:
        skew_direction(lam, t, J, omega, d)
        d_norm = np.sqrt(inner(d, d))
        J_size = 0.0  # |J|^2, Frobenius
        for i in range(n):
            for j in range(J.shape[1]):
                J_size += J[i, j] * J[i, j]
        if not d_norm > SKEW_FLAT * J_size * lam_norm:  # rounding: no direction
            w[:] = 0.0
            return
    else:
        cross(lam, t, table, d)
        d_norm = range_norm
    for i in range(n):
        w[i] = lam_norm * (d[i] * (orient / d_norm))


@kernel("void(f8[:, :], f8[:], f8[:], f8[:])", "(n,m),(n),(m)->(m)")
def range_slide(J, lam, grad_W, slide):
    """-grad_W (m,) projected off J^T lambda: an input that lowers W, a barrier on the
    ranges of the joints the inputs move (grad_W its gradient in u), along the level set
    of V. lambda^T J u = (J^T lambda)^T u = 0, so it leaves Vdot as it is, and Wdot gains
    -|projected grad_W|^2 <= 0 (docs/method.md, "The tailed robot's joint ranges")."""
    g = scratch(len(grad_W))
    tmatvec(J, lam, g)  # the only direction that changes V
    gg = inner(g, g)
    along = inner(g, grad_W) / gg if gg > 0.0 else 0.0
    for i in range(len(g)):
        slide[i] = -(grad_W[i] - along * g[i])


@kernel(
    "void(f8[:], f8[:, :], f8[:], f8[:], f8, f8, f8, f8, f8, f8[:, :], f8[:, :, :], b1, f8[:])",
    "(n),(n,m),(n),(n),(),(),(),(),(),(m,m),(n,n,n),()->(n)",
)
def nsa_rate(e, J, f, K, kK, kN, orient_band, switch_angle, orientation, omega, table, skew, r):
    """r = kK lambda + kN gamma w - f (n,), lambda = K e: the state rate NSA asks J u to
    make. NSA commands J+ r; NSA-QP tracks r through J under the limits."""
    n = len(e)
    lam, t = scratch(n), scratch(n)
    for i in range(n):
        lam[i] = K[i] * e[i]
    null_direction(J, t)
    avoidance_term(lam, t, J, orient_band, switch_angle, orientation, omega, table, skew, r)
    for i in range(len(e)):  # r holds gamma w
        r[i] = kK * lam[i] + kN * r[i] - f[i]


@kernel(
    "void(f8[:], f8[:, :], f8[:], f8[:], f8[:], f8, f8, f8, f8, f8, f8, f8[:, :], "
    "f8[:, :, :], b1, f8[:])",
    "(n),(n,m),(n),(m),(n),(),(),(),(),(),(),(m,m),(n,n,n),()->(m)",
)
def nsa_command(
    e,
    J,
    f,
    grad_W,
    K,
    kK,
    kN,
    orient_band,
    switch_angle,
    orientation,
    range_gain,
    omega,
    table,
    skew,
    u,
):
    """u = J+ r (m,), r NSA's state rate (`nsa_rate`), plus, with a `range_gain`, the
    range slide (`range_slide`) of the barrier gradient grad_W (zero where the inputs move
    no joint whose range the commands must keep)."""
    r = scratch(len(e))
    nsa_rate(e, J, f, K, kK, kN, orient_band, switch_angle, orientation, omega, table, skew, r)
    pinv_mv(J, r, u)
    if range_gain > 0.0:
        lam, slide, grad = scratch(len(e)), scratch(len(u)), scratch(len(u))
        for i in range(len(e)):
            lam[i] = K[i] * e[i]
        for i in range(len(u)):
            grad[i] = range_gain * grad_W[i]
        range_slide(J, lam, grad, slide)
        for i in range(len(u)):
            u[i] += slide[i]


@functools.lru_cache(maxsize=64)
def _omega(pairs: tuple[tuple[int, int], ...] | None, m: int) -> np.ndarray:
    pairs = default_pairs(m) if pairs is None else pairs
    check_pairs(pairs, m)
    omega = skew_input_form(pairs, m)
    omega.setflags(write=False)
    return omega


@dataclass(frozen=True)
class NSA(Controller):
    """`kN` scales the avoidance term; `orient_band` is delta, the width (relative to
    |lambda|) of null component over which the term fades in; `switch_angle` (rad, at most
    MAX_SWITCH_ANGLE) is how close to lambda || t the escape switch takes over;
    `orientation`, "towards" or "away", orients t relative to lambda. `form` picks w:
    "cross" (lambda x t, n = 3 or 7), "skew" (S lambda, S = J Omega J^T, any n) or "auto"
    (cross where it exists); `skew_pairs`, pairs of input indices, build Omega (default:
    consecutive pairs; an input left out spans ker Omega, so leave out one decoupled from
    the null direction). `cross_slots` (7-D cross product only): the octonion slot of each
    state component, a permutation of 0..6 (default: the state's order), which decides
    the three planes the term circles in about t (`cross_table`). `range_gain` (default
    0: off) adds the range slide (`range_slide`) where the system's inputs move joints
    whose ranges the commands must keep."""

    kN: float = 3.0
    orient_band: float = 0.1
    switch_angle: float = 1e-9
    orientation: str = "towards"
    form: str = "auto"
    skew_pairs: tuple | None = field(default=None, metadata={"check": "index_pairs"})
    range_gain: float = 0.0
    cross_slots: tuple | None = field(default=None, metadata={"check": "index_list"})

    name = "nsa"

    def __post_init__(self):
        super().__post_init__()
        if not (
            0 < self.kN < np.inf
            and 0 < self.orient_band <= 1
            and 0 < self.switch_angle <= MAX_SWITCH_ANGLE
        ):
            raise ValueError(
                f"{self.name}: need 0 < kN < inf, 0 < orient_band <= 1 and "
                f"0 < switch_angle <= {MAX_SWITCH_ANGLE}, got {self.params()}"
            )
        if self.orientation not in ORIENTATIONS:
            raise ValueError(
                f"{self.name}: orientation must be one of "
                f"{', '.join(ORIENTATIONS)}, got {self.orientation!r}"
            )
        if self.form not in FORMS:
            raise ValueError(
                f"{self.name}: form must be one of {', '.join(FORMS)}, got {self.form!r}"
            )
        if self.form == "cross" and self.skew_pairs is not None:
            raise ValueError(f"{self.name}: skew_pairs apply to form skew or auto, not cross")
        if not 0 <= self.range_gain < np.inf:
            raise ValueError(
                f"{self.name}: range_gain must be >= 0 and finite, got {self.range_gain}"
            )
        if self.cross_slots is not None:
            if self.form == "skew":
                raise ValueError(f"{self.name}: cross_slots apply to the cross product, not skew")
            cross_table(7, self.cross_slots)  # a permutation of the 7 slots, or ValueError

    def check_dimensions(self, n: int, m: int) -> None:
        super().check_dimensions(n, m)
        self.skew_form(n, m)
        if self.cross_slots is not None and n != 7:
            raise ValueError(f"cross_slots apply to the 7-D cross product; this state is {n}-D")

    def skew_form(self, n: int, m: int) -> np.ndarray | None:
        """Omega (m, m) for the skew form, None for the cross product; ValueError where the
        form or the pairs do not fit n states and m inputs."""
        if resolve_form(self.form, n) == "cross":
            if self.skew_pairs is not None:
                raise ValueError(
                    f"skew_pairs set, but form {self.form!r} is the cross product here"
                )
            return None
        return _omega(self.skew_pairs, m)

    def forms(self, n: int, m: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """What the kernels take for the form on n states and m inputs: Omega (m, m), the
        cross product's structure constants (n, n, n) and whether the form is skew; the
        one the form does not use is zeros. ValueError unless J+ has a one-dimensional null
        space (m = n - 1), the only one with a null direction t."""
        if m != n - 1:
            raise ValueError(f"J+ must have a one-dimensional null space; J is {n}x{m}")
        omega = self.skew_form(n, m)
        if omega is None:
            return np.zeros((m, m)), cross_table(n, self.cross_slots), False
        return omega, np.zeros((n, n, n)), True

    def rate_gains(self) -> tuple:
        """K, kK, kN, delta, the switch angle and the orientation's sign, as `nsa_rate`
        takes them."""
        orientation = ORIENTATIONS[self.orientation]
        K = np.asarray(self.K)
        return K, self.kK, self.kN, self.orient_band, self.switch_angle, orientation

    def target_rate(self, e, J, f):
        """lambda and r = kK lambda + kN gamma w - f (`nsa_rate`)."""
        return self.lam(e), nsa_rate.batch(e, J, f, *self.rate_gains(), *self.forms(*J.shape[-2:]))

    def command(self, e, J, f, limits=None):
        """NSA's input J+ r, plus, with `range_gain` and a system whose inputs move joints
        with ranges to keep (InputLimits.range_gradient), the range slide."""
        n, m = J.shape[-2:]
        grad = None if limits is None else limits.range_gradient
        K, kK, kN, band, switch, orientation = self.rate_gains()
        return nsa_command.batch(
            e,
            J,
            f,
            np.zeros(m) if grad is None else grad,
            K,
            kK,
            kN,
            band,
            switch,
            orientation,
            self.range_gain,
            *self.forms(n, m),
        )
