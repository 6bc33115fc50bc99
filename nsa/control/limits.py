"""Bringing commands into the actuators' ranges, and telling where they sit at a bound.

The runner limits every command of every point at every control step. The ways of doing
it differ point by point (in range or not, with drift or without, a feed-forward that fits
or not), which numpy can only express as every way computed for the whole batch and one
picked per point: some hundred calls a step. So the scaling runs as one compiled loop
over the points (`_limit_rows`, numba), each point taking its own branch. Its arithmetic
is numpy's, operation for operation and NaN for NaN, so that a limited command is the same
bits either way (tests/test_limits.py checks it against the written-out numpy).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from nsa.core.compiled import jit, scratch
from nsa.core.linalg import pinv_mv

if TYPE_CHECKING:
    from nsa.control.base import InputLimits

# How the runner brings a command into the actuators' ranges (actuator_commands): scaled down
# (its feed-forward kept where that fits), or clipped per actuator.
LIMITING = ("scale", "clip")


@jit
def _clip(v: float, low: float, high: float) -> float:
    """np.clip of one value: its max then min, NaN kept, the zeros' signs as numpy's."""
    if not (v != v or v > low):
        v = low
    if not (v != v or v < high):
        v = high
    return v


@jit
def _scale_whole(x, lo, hi, out, p) -> bool:
    """Command p of x (B, nu) scaled by the largest s <= 1 that meets every bound it heads
    towards, then clipped (limit_controls), into out[p]; whether it changed. Rows are
    indexed, not sliced: a slice per point costs more than the arithmetic."""
    scale = 1.0
    for i in range(x.shape[1]):
        # s * x in [lo, hi] <=> s in [first, last] (for x != 0)
        if x[p, i] > 0:
            last, first = hi[p, i] / x[p, i], lo[p, i] / x[p, i]
        elif x[p, i] < 0:
            last, first = lo[p, i] / x[p, i], hi[p, i] / x[p, i]
        else:
            last, first = np.inf, -np.inf
        if last > 0 and first <= 1 and last < scale:  # else no s >= 0 helps: clipped alone
            scale = last
    changed = scale < 1.0
    for i in range(x.shape[1]):
        v = _clip(x[p, i] * scale, lo[p, i], hi[p, i])
        out[p, i] = v
        changed |= v != x[p, i]
    return changed


@jit
def _feedback_share(x, a, lo, hi, p) -> float:
    """For command p of x = a + b (B, nu), its feed-forward a: the largest s in [0, 1]
    with a + s b within every bound."""
    room = np.inf
    for i in range(x.shape[1]):
        b = x[p, i] - a[p, i]
        if b > 0:
            r = (hi[p, i] - a[p, i]) / b
        elif b < 0:
            r = (lo[p, i] - a[p, i]) / b
        else:
            r = np.inf
        if room == room and not room < r:  # np.minimum: a NaN wins, and stays
            room = r
    s = room
    if s < 0.0:  # np.clip: NaN stays NaN
        s = 0.0
    elif s > 1.0:
        s = 1.0
    return s


@jit
def _scale_feedback(x, a, lo, hi, out, p) -> bool:
    """Command p of x = a + b with its feed-forward a in range: a + s b with the largest
    s in [0, 1] that meets every bound (limit_with_drift), into out[p]; whether s < 1."""
    s = _feedback_share(x, a, lo, hi, p)
    for i in range(x.shape[1]):
        out[p, i] = a[p, i] + s * (x[p, i] - a[p, i])
    return s < 1.0


def into_limits(U: np.ndarray, limits: InputLimits) -> np.ndarray:
    """Plans U (B, ..., m) with every knot u scaled by the share of it that the limits
    take, c held: the largest s in [0, 1] with lo <= s G u + c <= hi, the runner's rule
    for a command without drift (the planners' knots, nsa.control.mpc)."""
    B, m = U.shape[0], U.shape[-1]
    out = np.empty(U.shape)
    bounds = (limits.G, limits.c, limits.lo, limits.hi)
    rows = (np.ascontiguousarray(a, dtype=float) for a in bounds)
    _into_limits(*rows, np.ascontiguousarray(U).reshape(B, -1, m), out.reshape(B, -1, m))
    return out


@jit
def _scaled_into(G, c, lo, hi, u, out) -> None:
    """One knot u (m,) of a point with limits G (nu, m), c, lo, hi (nu,): u scaled by the
    largest share s in [0, 1] with lo <= s G u + c <= hi, into out (m,)."""
    nu = len(c)
    x, a, low, high = scratch((1, nu)), scratch((1, nu)), scratch((1, nu)), scratch((1, nu))
    for i in range(nu):
        gu = 0.0
        for j in range(len(u)):
            gu += G[i, j] * u[j]
        x[0, i], a[0, i], low[0, i], high[0, i] = gu + c[i], c[i], lo[i], hi[i]
    share = _feedback_share(x, a, low, high, 0)
    for j in range(len(u)):
        out[j] = u[j] * share


@jit
def _into_limits(G, c, lo, hi, U, out) -> None:
    """into_limits over every point b and knot r of U (B, R, m)."""
    for b in range(U.shape[0]):
        for r in range(U.shape[1]):
            _scaled_into(G[b], c[b], lo[b], hi[b], U[b, r], out[b, r])


@jit
def _in_range(x, lo, hi, p) -> bool:
    """Whether every x[p, i] is within [lo[p, i], hi[p, i]] (NaN is not)."""
    inside = True
    for i in range(x.shape[1]):
        inside &= x[p, i] >= lo[p, i] and x[p, i] <= hi[p, i]
    return inside


@jit
def _limit_row(x, lo, hi, held, keep, out, p) -> bool:
    """Command p of x (B, nu) into [lo[p], hi[p]], into out[p]: left as it is where it is
    in range (held[p] is then not read); else its feedback scaled where `keep` and its
    feed-forward held[p] fits; else scaled whole. Whether it changed."""
    if _in_range(x, lo, hi, p):
        for i in range(x.shape[1]):
            out[p, i] = x[p, i]
        return False
    if keep and _in_range(held, lo, hi, p):
        return _scale_feedback(x, held, lo, hi, out, p)
    return _scale_whole(x, lo, hi, out, p)


@jit
def _limit_rows(x, lo, hi, held, keep, out, changed) -> None:
    """Every command x[p] (B, nu) into [lo[p], hi[p]] (`_limit_row`, keep[p] to keep its
    feed-forward). Writes out (B, nu) and changed (B,)."""
    for p in range(x.shape[0]):
        changed[p] = _limit_row(x, lo, hi, held, keep[p], out, p)


def _rows(x, bounds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x (B, nu) contiguous and the bounds (nu, 2) or (B, nu, 2) as lo, hi (B, nu),
    strided: one compiled signature serves every caller."""
    x = np.ascontiguousarray(x, dtype=float)
    bounds = np.asarray(bounds, dtype=float)
    lo, hi = bounds[..., 0], bounds[..., 1]
    if lo.shape != x.shape:  # (nu, 2) for every point: broadcast (a no-op costs as much)
        lo, hi = np.broadcast_to(lo, x.shape), np.broadcast_to(hi, x.shape)
    return x, lo, hi


def _limit(ctrl, ctrlrange, held, keep) -> tuple[np.ndarray, np.ndarray]:
    return _limit_in(*_rows(ctrl, ctrlrange), held, keep)


def _limit_in(ctrl, lo, hi, held, keep) -> tuple[np.ndarray, np.ndarray]:
    """`_limit` of the rows `_rows` gives."""
    held = np.ascontiguousarray(np.broadcast_to(held, ctrl.shape), dtype=float)
    out, changed = np.empty_like(ctrl), np.empty(len(ctrl), dtype=bool)
    _limit_rows(ctrl, lo, hi, held, keep, out, changed)
    return out, changed


def limit_controls(ctrl: np.ndarray, ctrlrange: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bring each command vector (B, nu) into the actuators' ranges: ctrlrange (nu, 2), or
    (B, nu, 2), one per simulation, where the admissible controls depend on the state
    (`System.control_range`).

    The command is scaled down as a whole, which keeps its direction where per-actuator
    clipping would change it, by the largest scale s <= 1 that meets every bound the
    command heads towards. A component that no scale s >= 0 can bring into range (a
    reverse command to a one-way thruster with range [0, hi], or one below a positive
    lower bound) takes no part in the scale and is clipped alone, so that it neither
    zeroes the rest nor leaves its range. With zero inside every range this is the plain
    common scaling. A command in range is left as it is. Returns the limited controls and
    whether each was changed.
    """
    return _limit(ctrl, ctrlrange, ctrl, np.zeros(len(ctrl), dtype=bool))


def limit_with_drift(
    ctrl: np.ndarray, held: np.ndarray, ctrlrange: np.ndarray, keep: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Bring each command (B, nu) into range keeping its drift-cancelling part `held`.

    The command is ctrl = a + b with a = `held`, the controls of the feed-forward input
    -J+ f (and the inner loop's offset c), and b the feedback part. Scaling the whole of
    ctrl would scale a too, which then stops cancelling the drift (docs/method.md,
    "Limits under drift"); instead the feedback is scaled, ctrl(s) = a + s b with the
    largest s in [0, 1] that meets every bound. Where even a is out of range no s helps:
    those fall back to `limit_controls` of the whole command, as do the points outside
    `keep` (B,) bool, where given. A command in range is left as it is. Returns the
    limited controls and whether each was changed.
    """
    keep = np.ones(len(ctrl), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    return _limit(ctrl, ctrlrange, held, keep)


@jit
def _command_rows(G, u, c, lo, hi, J, f, clip, stopped, x, held, out, bounded, finite):
    """Per point p: out[p] = G u + c into [lo, hi] (`actuator_commands`), zero where
    stopped[p] or where it is not finite; bounded[p], whether a control of out[p] sits
    at a bound (at_bound_of); finite[p], whether every control was finite. x and held
    (B, nu) are the loop's room for G u + c and its feed-forward."""
    nu, m, n = G.shape[1], G.shape[2], J.shape[1]
    solved, negated = scratch(m), scratch(n)
    for p in range(len(u)):
        for i in range(nu):
            s = 0.0
            for j in range(m):
                s += G[p, i, j] * u[p, j]
            x[p, i] = s + c[p, i]
        if clip:
            for i in range(nu):
                out[p, i] = _clip(x[p, i], lo[p, i], hi[p, i])
        else:
            if not _in_range(x, lo, hi, p):  # the feed-forward, which _limit_row reads then
                drift = False
                for i in range(n):
                    negated[i] = -f[p, i]
                    drift |= f[p, i] != 0.0
                for i in range(nu):  # the controls of -J+ f, and the inner loop's offset
                    held[p, i] = c[p, i]
                if drift:  # -J+ f is zero where f is: c alone, without the solve
                    pinv_mv(J[p], negated, solved)
                    for i in range(nu):
                        s = 0.0
                        for j in range(m):
                            s += G[p, i, j] * solved[j]
                        held[p, i] = s + c[p, i]
            _limit_row(x, lo, hi, held, True, out, p)
        finite[p] = True
        for i in range(nu):
            finite[p] &= np.isfinite(out[p, i])
        hit = False
        for i in range(nu):
            if stopped[p] or not finite[p]:
                out[p, i] = 0.0
            hit |= at_bound_of(out[p, i], lo[p, i], hi[p, i])
        bounded[p] = hit


def actuator_commands(
    G: np.ndarray,
    u: np.ndarray,
    c: np.ndarray,
    ctrlrange: np.ndarray,
    limiting: str,
    J: np.ndarray,
    f: np.ndarray,
    stopped: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The controls (B, nu) of the inputs u (B, m), G u + c, brought into ctrlrange (nu, 2)
    or (B, nu, 2): clipped per actuator (`limiting="clip"`), or scaled keeping the
    feed-forward (limit_with_drift, whose held part is the controls of the input -J+ f
    that cancels the drift, plus the inner loop's offset c), as a whole where even that
    is out of range. One rule for every point, with drift or without: the limited
    command is continuous in f, so that a drift of 1e-15 and one of exactly zero (still
    water; a momentum that rounding leaves at 0 or not) are limited alike. A command
    already in range is left as it is, and each point is limited by its own values
    alone, whatever points share its batch.

    Also (B,) each: whether a control sits at its bound (`at_bound`), and whether every
    control was finite. A point `stopped` (diverged or scored; none by default), or whose
    controls are not all finite, is given zeros. One compiled loop does it all, point by
    point: the runner calls it at every command."""
    if limiting not in LIMITING:
        raise ValueError(f"limiting must be one of {', '.join(LIMITING)}, got {limiting!r}")
    u = np.ascontiguousarray(u, dtype=float)
    B, nu = len(u), G.shape[-2]
    bounds = np.asarray(ctrlrange, dtype=float)
    lo, hi = bounds[..., 0], bounds[..., 1]
    if lo.shape != (B, nu):  # (nu, 2) for every point: broadcast (a no-op costs as much)
        lo, hi = np.broadcast_to(lo, (B, nu)), np.broadcast_to(hi, (B, nu))
    stopped = np.zeros(B, dtype=bool) if stopped is None else stopped
    room, held, out = np.empty((B, nu)), np.empty((B, nu)), np.empty((B, nu))
    saturated, finite = np.empty(B, dtype=bool), np.empty(B, dtype=bool)
    _command_rows(
        *(np.asarray(a, dtype=float) for a in (G, u, c, lo, hi, J, f)),
        limiting == "clip",
        stopped,
        room,
        held,
        out,
        saturated,
        finite,
    )
    return out, saturated, finite


@jit
def at_bound_of(x: float, low: float, high: float) -> bool:
    """Whether x is at or beyond low or high, each bound brought in by the slack
    1e-9 (1 + |bound|) (1e-9 for an infinite one)."""
    low += 1e-9 * (1.0 + abs(low)) if np.isfinite(low) else 1e-9
    high -= 1e-9 * (1.0 + abs(high)) if np.isfinite(high) else 1e-9
    return x <= low or x >= high


@jit
def _at_bound_rows(x, lo, hi, out) -> None:
    """out[p]: whether any x[p, i] is at or beyond lo[p, i] or hi[p, i] (at_bound_of)."""
    for p in range(x.shape[0]):
        hit = False
        for i in range(x.shape[1]):
            hit |= at_bound_of(x[p, i], lo[p, i], hi[p, i])
        out[p] = hit


def at_bound(value: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(B,) whether any component of value (B, nu) sits on (or beyond) its bound, bounds
    (nu, 2) or (B, nu, 2), up to a rounding slack: what limiting put at a bound counts."""
    out = np.empty(len(value), dtype=bool)
    _at_bound_rows(*_rows(value, bounds), out)
    return out
