"""Per-point outcomes of a closed-loop sweep, tracked online at physics rate, and their summary.

A point converges when every error measure is within its tolerance from some time on, to the
end of the horizon; its time to converge is the first time from which that holds. A point
that diverged is never counted as converged. A point that the system scored before the
horizon (a jump at touchdown) ends there: it converged if it was within tolerance from some
time on up to that moment, and its final error is the one at that moment.

Beside that yes-or-no, practical stability is measured by the neighbourhood a point holds:
Delta, per measure, the largest value of the measure over the final window, the last
FINAL_WINDOW of the horizon's steps (every physics step counted) - the ultimate bound - and
the time to reach it: the first recorded sample from which every measure stays within
max(NEIGHBOURHOOD_FACTOR x Delta, its tolerance) to the end (resolved to the recorded
samples' spacing, at most horizon / record_samples). Not Delta itself: a decaying error is
within its own final-window maximum from the window's start on, whatever the controller,
so that time would measure the horizon. A run settling on a neighbourhood (drift) reaches
twice its bound when its transient has decayed to the bound's size; a run whose error
decays to zero reaches its tolerance, the time it converges. docs/method.md, "Delta".
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from nsa.control.limits import at_bound_of
from nsa.core.compiled import jit
from nsa.systems.actuators import ForceEnvelope, motor_bounds

if TYPE_CHECKING:
    from nsa.systems import System

FINAL_WINDOW = 0.25  # the last quarter of the horizon: where Delta is measured
NEIGHBOURHOOD_FACTOR = 2.0  # reached: within this many times Delta (or the tolerance)


@jit
def _observe_rows(measured, tolerance, k, in_window, last_outside, neighbourhood) -> None:
    """Per point p: last_outside[p] = k where a measure is at or beyond its tolerance (or
    not finite); in the final window, each measure's running maximum (a non-finite one
    counts as infinite)."""
    for p in range(measured.shape[0]):
        outside = False
        for j in range(measured.shape[1]):
            value = measured[p, j]
            finite = np.isfinite(value)
            outside |= value >= tolerance[j] or not finite
            if in_window:
                neighbourhood[p, j] = max(neighbourhood[p, j], value if finite else np.inf)
        if outside:
            last_outside[p] = k


@jit
def _actuate_rows(
    saturated,
    force,
    velocity,
    stopped,
    dt,
    forcerange,
    slot,
    gain,
    constant,
    vmax,
    saturated_steps,
    effort,
    active_steps,
) -> None:
    """Per point still stepped: one more step, saturated (as flagged, or with a force on
    the envelope at its velocity, `ForceEnvelope.rows`) or not, and its power's effort."""
    for p in range(force.shape[0]):
        if stopped[p]:
            continue
        power = 0.0
        hit = saturated[p]
        for i in range(force.shape[1]):
            power += abs(force[p, i] * velocity[p, i])
            low, high = forcerange[p, i, 0], forcerange[p, i, 1]
            j = slot[i]
            if j >= 0:
                low, high = motor_bounds(
                    low, high, velocity[p, i], gain[p, j], constant[p, j], vmax[p, j]
                )
            hit |= at_bound_of(force[p, i], low, high)
        effort[p] += power * dt
        saturated_steps[p] += hit
        active_steps[p] += 1


class Tracker:
    """Accumulates, step by step and batched, what the summary needs: no trajectory kept."""

    def __init__(self, n_points: int, tolerance: np.ndarray, dt: float, horizon_steps: int = 0):
        self.tolerance = np.asarray(tolerance, dtype=float)
        self.dt = dt
        self.horizon_steps = horizon_steps
        # Delta: the max of each measure over steps k >= window_start
        self.window_start = math.floor((1.0 - FINAL_WINDOW) * horizon_steps)
        self.neighbourhood = np.full((n_points, len(self.tolerance)), -np.inf)
        self.sample_steps: list[int] = []
        self.samples: list[np.ndarray] = []
        self.last_outside = np.full(n_points, -1)  # last step whose state was outside
        self.effort = np.zeros(n_points)  # J: integral of sum |actuator power|
        self.saturated_steps = np.zeros(n_points, dtype=np.int64)
        self.events: dict[str, np.ndarray] = {}  # per point, steps a controller flagged
        self.active_steps = np.zeros(n_points, dtype=np.int64)  # steps while not stopped
        self.stop_steps: np.ndarray | None = None  # steps with a joint at its stop
        self.steps = 0

    def observe(self, k: int, measured: np.ndarray) -> None:
        """The error measures (B, M) of the state after k steps."""
        _observe_rows(
            np.ascontiguousarray(measured, dtype=float),
            self.tolerance,
            k,
            k >= self.window_start,
            self.last_outside,
            self.neighbourhood,
        )

    def sample(self, k: int, measured: np.ndarray) -> None:
        """The measures at a recorded step k, for the time to enter the neighbourhood."""
        self.sample_steps.append(k)
        self.samples.append(np.array(measured))

    def time_to_neighbourhood(self, bound: np.ndarray) -> np.ndarray:
        """Per point, the first sampled time from which every measure stays <= its bound
        (B, M)."""
        if not self.samples:
            return np.full(len(bound), np.nan)
        m = np.stack(self.samples)  # (R, B, M): a contiguous copy per sample
        bound = bound * (1 + 1e-12)
        outside = (m > bound).any(axis=-1)  # (R, B)
        R = len(outside)
        last = np.where(outside.any(axis=0), R - 1 - np.argmax(outside[::-1], axis=0), -1)
        first_in = np.minimum(last + 1, R - 1)
        return np.asarray(self.sample_steps, dtype=float)[first_in] * self.dt

    def actuate(
        self,
        saturated: np.ndarray,
        force: np.ndarray,
        velocity: np.ndarray,
        stopped: np.ndarray,
        envelope: ForceEnvelope | None = None,
    ) -> None:
        """One step's actuator saturation flags (B,), the actuators' forces and velocities
        (B, nu), whose absolute mechanical power sum |force velocity| the effort integrates,
        and which simulations are no longer stepped (B,): they count nothing. A step is
        saturated where flagged, or, given the actuators' `envelope`, where a force sits on
        (or beyond) it at its velocity, up to `limits.at_bound`'s rounding slack."""
        if envelope is None:
            envelope = ForceEnvelope.unbounded(force.shape[1])
        _actuate_rows(
            saturated,
            force,
            velocity,
            stopped,
            self.dt,
            *envelope.rows(len(force)),
            self.saturated_steps,
            self.effort,
            self.active_steps,
        )
        self.steps += 1

    def hold(self, k: int, measured: np.ndarray, active: np.ndarray | None = None) -> None:
        """The steps after k to the horizon at the measures (B, M) of step k, unactuated:
        what `observe` and `actuate` would record if every state stayed as it is."""
        rest = self.horizon_steps - k
        if rest <= 0:
            return
        # The same measures at every later step: observing them at the last one records all
        # that the steps in between would (the last step outside, the window's maximum).
        self.observe(self.horizon_steps, measured)
        self.active_steps += rest if active is None else rest * active
        self.steps += rest

    def count(self, events: dict[str, np.ndarray], diverged: np.ndarray) -> None:
        """One step's controller events, each (B,) bool; diverged points are not counted."""
        for name, flags in events.items():
            total = self.events.setdefault(name, np.zeros(len(diverged), dtype=np.int64))
            total += np.asarray(flags, dtype=bool) & ~diverged

    def at_stop(self, flags: np.ndarray) -> None:
        """One step's flags (B,): a joint at its stop (System.at_stop)."""
        if self.stop_steps is None:
            self.stop_steps = np.zeros(len(flags), dtype=np.int64)
        self.stop_steps += flags

    def records(
        self, final_measured: np.ndarray, diverged: np.ndarray, scored_at: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Per-point records once the last state (after `steps` steps) has been observed.
        `scored_at` (B,): the step at which a point was scored and stopped, -1 if never."""
        if scored_at is None:
            scored_at = np.full(len(diverged), -1)
        scored = scored_at >= 0
        end = np.where(scored, scored_at, self.steps)  # the moment each point is judged
        converged = (self.last_outside < end) & ~diverged
        time = np.where(converged, (self.last_outside + 1) * self.dt, np.nan)
        final = np.where(diverged[:, None], np.nan, final_measured)
        # Fractions of the steps a point was stepped: a scored point's end at its scoring.
        steps = np.maximum(np.where(scored, self.active_steps, self.steps), 1)
        delta = np.where(
            diverged[:, None] | ~np.isfinite(self.neighbourhood), np.nan, self.neighbourhood
        )
        enter = np.where(
            np.isfinite(delta).all(axis=1),
            self.time_to_neighbourhood(
                np.maximum(NEIGHBOURHOOD_FACTOR * np.nan_to_num(delta, nan=np.inf), self.tolerance)
            ),
            np.nan,
        )
        out = {
            "converged": converged,
            "diverged": diverged,
            "time_to_converge": time,
            "final_error": final,
            "effort": self.effort,
            "saturation": self.saturated_steps / steps,
            "scored": scored,
            "scored_time": np.where(scored, scored_at * self.dt, np.nan),
            **{f"event_{name}": total for name, total in self.events.items()},
            "neighbourhood": delta,
            "time_to_neighbourhood": enter,
        }
        if self.stop_steps is not None:
            out["at_stop"] = self.stop_steps / steps
        return out


def _pct(values: np.ndarray, q: float) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.percentile(values, q)) if values.size else None


def _counts(reasons: np.ndarray) -> dict[str, int]:
    names, counts = np.unique(reasons.astype(str), return_counts=True)
    return {str(k): int(c) for k, c in zip(names, counts)}


def summarize(records: dict[str, np.ndarray], measure_names: list[str]) -> dict:
    """One controller's summary over a grid: the numbers the table and summary.json show."""
    converged, diverged = records["converged"], records["diverged"]
    time = records["time_to_converge"]
    alive = ~diverged
    return {
        "n": int(converged.size),
        "converged": int(converged.sum()),
        "converged_fraction": float(converged.mean()) if converged.size else 0.0,
        "diverged": int(diverged.sum()),
        "failures": _counts(records["failure"][diverged]) if "failure" in records else {},
        "time_to_converge": {"median": _pct(time, 50), "p90": _pct(time, 90)},
        "final_error": {
            name: {
                q: _pct(records["final_error"][:, i], p)
                for q, p in (("p50", 50), ("p90", 90), ("max", 100))
            }
            for i, name in enumerate(measure_names)
        },
        "effort": {
            "median": _pct(records["effort"][alive], 50),
            "mean": float(records["effort"][alive].mean()) if alive.any() else None,
        },
        "saturation": float(records["saturation"][alive].mean()) if alive.any() else None,
        "events": {
            key.removeprefix("event_"): {"points": int((v > 0).sum()), "steps": int(v.sum())}
            for key, v in records.items()
            if key.startswith("event_")
        },
        **_optional(records, alive),
        **(
            {
                "neighbourhood": {
                    name: {
                        q: _pct(records["neighbourhood"][:, i], p)
                        for q, p in (("p50", 50), ("p90", 90), ("max", 100))
                    }
                    for i, name in enumerate(measure_names)
                },
                "time_to_neighbourhood": {
                    "median": _pct(records["time_to_neighbourhood"], 50),
                    "p90": _pct(records["time_to_neighbourhood"], 90),
                },
            }
            if "neighbourhood" in records
            else {}
        ),
        **{
            key: _counts(records[key][records[key] != ""])
            for key in ("unreachable", "scored_failure")
            if key in records
        },
        **by_null_drift(records, measure_names),
    }


# At most this many groups of equal drift in the null space; more distinct values (random
# starts) are binned by quantile into that many.
DRIFT_GROUPS = 8


def drift_groups(null_drift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each point's group (B,) and the groups' representative drift (G,): the distinct
    values (to 1e-6, a lattice's) or, beyond DRIFT_GROUPS of them, quantile bins and
    their medians."""
    values = np.round(null_drift, 6)
    distinct = np.unique(values)
    if len(distinct) <= DRIFT_GROUPS:
        return np.searchsorted(distinct, values), distinct
    edges = np.quantile(values, np.linspace(0, 1, DRIFT_GROUPS + 1)[1:-1])
    group = np.searchsorted(edges, values, side="right")
    used = np.unique(group)
    return np.searchsorted(used, group), np.array([np.median(values[group == g]) for g in used])


def by_null_drift(records: dict[str, np.ndarray], measure_names: list[str]) -> dict:
    """Where the drift at the target has a part in the null space of J+ at some points,
    which no input cancels (System.null_drift): Delta (p50 per measure) and convergence by
    the size of that part, the headline of a drift benchmark. None elsewhere."""
    drift = records.get("null_drift")
    if drift is None or "neighbourhood" not in records or not (drift > 0).any():
        return {}
    group, value = drift_groups(drift)
    rows = []
    for g, v in enumerate(value):
        k = group == g
        rows.append(
            {
                "null_drift": float(v),
                "n": int(k.sum()),
                "converged": int(records["converged"][k].sum()),
                "neighbourhood_p50": {
                    name: _pct(records["neighbourhood"][k, i], 50)
                    for i, name in enumerate(measure_names)
                },
            }
        )
    return {"by_null_drift": rows}


def _optional(records: dict[str, np.ndarray], alive: np.ndarray) -> dict:
    """What only some systems record: scored runs (their count and scoring times), the
    fraction of steps with a joint at its stop (mean, and how many points ever touched one)."""
    out = {}
    if "scored" in records and records["scored"].any():
        out["scored"] = {
            "n": int(records["scored"].sum()),
            "time_median": _pct(records["scored_time"], 50),
        }
    if "at_stop" in records:
        stop = records["at_stop"][alive]
        out["at_stop"] = {
            "mean": float(stop.mean()) if stop.size else None,
            "points": int((stop > 0).sum()),
        }
    return out


def null_line_distance(system: System, target: np.ndarray, final_state: np.ndarray):
    """How far the final states (file units) lie from the system's null-space line."""
    line = system.null_space_line(target)
    if line is None:
        return None
    point, direction = line
    d = final_state[:, list(system.drawing.plane)] - point
    dist = np.abs(d[:, 0] * direction[1] - d[:, 1] * direction[0])
    dist = dist[np.isfinite(dist)]
    return {"median": float(np.median(dist)), "max": float(dist.max())} if dist.size else None
