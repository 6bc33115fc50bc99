"""The one closed loop for every system: a whole grid in lockstep in one `mujoco.batch.Batch`.

Each physics step: read the state, compute the control (every control period, from the
measurement its sensing gives), write `ctrl`, step. No Python loop runs over simulations.
A simulation that goes unstable (a non-finite state or command, a MuJoCo warning, a
`SimulationError`) is marked diverged with the reason, and stops; the others go on. Nothing
is recorded of a diverged simulation after its failure: MuJoCo resets it to the model's
default pose, which must not read as a state it reached. A simulation that the system
scores (`System.scored`, e.g. a jump at touchdown) stops too, without failing: its state is
kept as it was at that moment, so its records judge that moment.

What an episode is (target, tolerances, sensing, limiting, its steps and the steps it
records) is one value, an `Episode`, built from a benchmark (`Episode.from_benchmark`) or
directly; `run_episode` runs it from a batch of starts, `rollout` is the same run from
keyword arguments. The lanes (nsa.run.lanes) and the merge of their parts (`concatenate`)
are around the loop; `_closed_loop` is the loop itself.
"""

from __future__ import annotations

import copy
import math
import os
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from nsa.benchmark.model_params import ModelValues
from nsa.benchmark.sensing import Measurement, Sensing
from nsa.control import BaseController, InputLimits
from nsa.control.limits import LIMITING, actuator_commands
from nsa.core.compiled import jit
from nsa.core.gl import import_mujoco
from nsa.run.lanes import default_lanes
from nsa.run.metrics import Tracker
from nsa.systems import System
from nsa.systems.actuators import ForceEnvelope
from nsa.systems.base import Batch

if TYPE_CHECKING:
    from nsa.benchmark import Benchmark

mujoco = import_mujoco()  # through the guard: a sweep must not need OpenGL

WARNING_NAMES = {
    int(v): k.removeprefix("mjWARN_")
    for k, v in mujoco.mjtWarning.__members__.items()
    if k != "mjNWARNING"
}


@dataclass
class Rollout:
    """The outcome of one controller over a set of initial states."""

    records: dict[str, np.ndarray]  # per point, see metrics.Tracker.records
    times: np.ndarray  # (R,) times of the recorded samples
    trajectory: np.ndarray  # (B, R, n) float32, decimated states in file units (degrees);
    # NaN from a diverged simulation's failure on
    error: str | None = None  # why the controller failed as a whole (it raised, or gave u
    # of the wrong shape); every point it still ran is then diverged with this reason

    def take(self, index) -> Rollout:
        """The rollout of the starts `index` (a slice or indices) alone."""
        records = {k: v[index] for k, v in self.records.items()}
        return Rollout(records, self.times, self.trajectory[index], self.error)


def concatenate(parts: list[Rollout]) -> Rollout:
    """The rollouts of consecutive blocks of starts, in start order, as one: a rollout's
    lanes, or a sweep's chunks (nsa.run.scale). A record that some blocks lack (a controller
    event raised in some block only) counts zero steps in the others."""
    keys = list(dict.fromkeys(k for r in parts for k in r.records))
    records = {
        k: np.concatenate(
            [
                r.records[k]
                if k in r.records
                else np.zeros(len(r.records["converged"]), dtype=np.int64)
                for r in parts
            ]
        )
        for k in keys
    }
    trajectory = np.concatenate([r.trajectory for r in parts])
    error = next((r.error for r in parts if r.error is not None), None)
    return Rollout(records, parts[0].times, trajectory, error)


RECORD_SAMPLES = 400  # the most samples a simulation's trajectory keeps, by default
RECORD_MB = 64.0  # the most megabytes a rollout's trajectories take, by default


def episode_steps(horizon: float, dt: float) -> int:
    """The physics steps of `dt` seconds in `horizon` seconds (at least one)."""
    if not (math.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be positive and finite, got {horizon}")
    return max(1, round(horizon / dt))


def sampled_steps(
    steps: int,
    simulations: int,
    n: int,
    record_samples: int = RECORD_SAMPLES,
    record_mb: float = RECORD_MB,
) -> np.ndarray:
    """The steps whose states an episode of `steps` steps records: every few steps from
    the first, and the last: at most `record_samples` per simulation, and at most
    `record_mb` megabytes of states (float32, `n` components) for `simulations`
    simulations in all, whichever is coarser. The one sampling rule: a sweep's chunks
    record the samples of the whole sweep by giving it the whole sweep's `simulations`."""
    every = max(
        math.ceil((steps + 1) / record_samples),
        math.ceil((steps + 1) * simulations * n * 4 / (record_mb * 2**20)),
    )
    return np.unique(np.r_[np.arange(0, steps + 1, every), steps])  # the end included


@dataclass(frozen=True, eq=False)
class Episode:
    """What one run of a controller is, the same for every start: the error driven to
    `target` (the state, internal units) and judged by `tolerance` (one per error
    measure), the controller seeing through `sensing` and its commands brought into the
    actuators' ranges by `limiting` (one of LIMITING, see
    nsa.control.limits.actuator_commands), for `steps` physics steps, the states recorded
    at the steps `sampled` (increasing, ending at `steps`; see sampled_steps)."""

    target: np.ndarray
    tolerance: np.ndarray
    steps: int
    sampled: np.ndarray
    sensing: Sensing = Sensing()
    limiting: str = "scale"

    def __post_init__(self):
        if self.limiting not in LIMITING:
            raise ValueError(
                f"limiting must be one of {', '.join(LIMITING)}, got {self.limiting!r}"
            )
        if not (isinstance(self.steps, int | np.integer) and self.steps >= 1):
            raise ValueError(f"steps must be a whole number of at least 1, got {self.steps!r}")
        sampled = np.asarray(self.sampled)
        if not (
            sampled.ndim == 1
            and len(sampled)
            and np.issubdtype(sampled.dtype, np.integer)
            and sampled[0] >= 0
            and (np.diff(sampled) > 0).all()
            and sampled[-1] == self.steps
        ):
            raise ValueError(
                f"sampled must be increasing steps from 0 on, the last {self.steps}; "
                f"got {self.sampled!r}"
            )
        object.__setattr__(self, "sampled", sampled)

    @classmethod
    def from_benchmark(
        cls,
        benchmark: Benchmark,
        system: System,
        label: str,
        *,
        simulations: int,
        record_samples: int = RECORD_SAMPLES,
        record_mb: float = RECORD_MB,
    ) -> Episode:
        """Controller `label`'s episode of `benchmark` on `system` (benchmark.make_system): its
        target, tolerances, sensing, limiting and horizon, the states sampled as those of
        `simulations` simulations under record_samples and record_mb (sampled_steps)."""
        target, tolerance = benchmark.target_state(system), benchmark.tolerances(system)
        limiting = benchmark.limiting(label)
        steps = episode_steps(benchmark.horizon, system.dt)
        sampled = sampled_steps(steps, simulations, system.n, record_samples, record_mb)
        return cls(target, tolerance, steps, sampled, benchmark.sensing, limiting)


Observer = Callable[[int, mujoco.batch.Batch, np.ndarray], None]


def rollout(
    system: System,
    controller: BaseController,
    x0: np.ndarray,
    target: np.ndarray,
    horizon: float,
    tolerance: np.ndarray,
    *,
    sensing: Sensing = Sensing(),
    limiting: str = "scale",
    record_samples: int = RECORD_SAMPLES,
    record_mb: float = RECORD_MB,
    nthread: int = 0,
    lanes: int | None = None,
    progress: bool = True,
    desc: str | None = None,
    points: np.ndarray | None = None,
    observer: Observer | None = None,
    model_values: ModelValues | None = None,
) -> Rollout:
    """Run `controller` on `system` from every initial condition x0 (B, n or n + setup)
    for `horizon` seconds: run_episode of the Episode these arguments give, its states
    recorded at most `record_samples` per simulation and at most `record_mb` megabytes in
    all, whichever is coarser (sampled_steps). Commands beyond the actuators' ranges are
    scaled down (`limiting="scale"`) or clipped per actuator (`"clip"`), as
    nsa.control.limits.actuator_commands says. The other arguments are run_episode's."""
    # checked in the order they always have been; run_episode checks the starts again
    steps = episode_steps(horizon, system.dt)
    if limiting not in LIMITING:
        raise ValueError(f"limiting must be one of {', '.join(LIMITING)}, got {limiting!r}")
    x0, points = _starts(system, x0, points, model_values)
    sensing.validate(system.state_names, system.dt, system.rate_names)
    sampled = sampled_steps(steps, len(x0), system.n, record_samples, record_mb)
    return run_episode(
        system,
        controller,
        Episode(target, tolerance, steps, sampled, sensing, limiting),
        x0,
        nthread=nthread,
        lanes=lanes,
        progress=progress,
        desc=desc,
        points=points,
        observer=observer,
        model_values=model_values,
    )


def run_episode(
    system: System,
    controller: BaseController,
    episode: Episode,
    x0: np.ndarray,
    *,
    nthread: int = 0,
    lanes: int | None = None,
    progress: bool = True,
    desc: str | None = None,
    points: np.ndarray | None = None,
    observer: Observer | None = None,
    model_values: ModelValues | None = None,
) -> Rollout:
    """Run `controller` on `system` through `episode` from every initial condition x0
    (B, n or n + setup).

    `nthread` CPU threads (0: all) run it as `lanes` sub-batches side by side, each its
    own Batch on nthread / lanes threads and its own (shallow) copy of the system. One
    Batch's threads share out the physics only, and the Python between the steps (the
    law, the maps, the records) then runs alone; lanes overlap one lane's Python with
    another's physics (Batch.step releases the GIL). Each simulation is independent of the
    others, so the outcome is the same whatever the lanes (tests/test_rollout.py). By
    default (None) `nsa.run.lanes.default_lanes` picks them from the starts' count; an
    `observer` needs the one Batch, so it runs one lane.

    `observer(k, batch, diverged)`, if given, sees the batch after every step k (k = 0
    before the first) and which simulations have diverged by then, e.g. to render frames.
    `points` (B,): the global index of each start in its sweep (default 0 to B - 1),
    which keys its sensor noise (nsa.benchmark.sensing.Measurement): a start run twice with one
    index senses the same noise. `model_values`: per-simulation model parameters (one row
    per start), written into the Batch with Batch.expand; each lane takes its own starts'
    rows.
    """
    x0, points = _starts(system, x0, points, model_values)
    episode.sensing.validate(system.state_names, system.dt, system.rate_names)
    B = len(x0)
    threads = nthread or os.cpu_count() or 1
    if lanes is None:
        lanes = 1 if observer is not None else default_lanes(B, threads)
    if not 1 <= lanes <= max(1, B) or (observer is not None and lanes > 1):
        raise ValueError(f"lanes must be 1 to {B} (1 with an observer), got {lanes}")
    bar = tqdm(
        total=episode.steps,
        desc=desc or controller.name,
        disable=not progress,
        file=sys.stderr,
        mininterval=0.5,
        unit="step",
    )
    # A system keeps per-batch state (views of its Batch, an estimate) in attributes that
    # set_state assigns: a shallow copy per lane keeps each lane's to itself.
    systems = [system] + [copy.copy(system) for _ in range(lanes - 1)]

    def lane(i: int, part: np.ndarray) -> Rollout:
        return _closed_loop(
            systems[i],
            controller,
            episode,
            x0[part],
            points=points[part],
            model_values=None if model_values is None else model_values.take(part),
            nthread=max(1, threads // lanes) if lanes > 1 else nthread,
            bar=bar if i == 0 else None,
            observer=observer,
        )

    parts = np.array_split(np.arange(B), lanes)
    if lanes == 1:
        out = lane(0, parts[0])
    else:
        with ThreadPoolExecutor(lanes) as pool:
            out = concatenate(list(pool.map(lane, range(lanes), parts)))
    bar.update(episode.steps - bar.n)
    bar.close()
    return out


def _starts(
    system: System, x0, points: np.ndarray | None, model_values: ModelValues | None
) -> tuple[np.ndarray, np.ndarray]:
    """The starts x0 (B, n or n + setup) as floats and their global indices, checked
    against the system, each other and the model values."""
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    B, n = x0.shape[0], system.n
    points = np.arange(B) if points is None else np.asarray(points)
    if points.shape != (B,):
        raise ValueError(f"points has shape {points.shape} for {B} starts")
    if x0.shape[1] not in (n, len(system.initial_names)):
        raise ValueError(
            f"{system.name}: initial conditions need {n} state components, "
            f"or {len(system.initial_names)} with the setup, got {x0.shape[1]}"
        )
    if model_values is not None and len(model_values.values) != B:
        raise ValueError(f"model_values has {len(model_values.values)} rows for {B} starts")
    return x0, points


@jit
def _no_finite_row(u, live) -> bool:
    """Whether some point is `live` (B,) and no live point's u (B, m) is finite: one pass,
    stopping at the first finite row."""
    anyone = False
    for p in range(u.shape[0]):
        if live[p]:
            anyone = True
            finite = True
            for i in range(u.shape[1]):
                finite &= np.isfinite(u[p, i])
            if finite:
                return False
    return anyone


def checked_command(
    controller: BaseController, e, J, f, limits, m: int, inputs, live: np.ndarray, model=None
) -> tuple:
    """The controller's (u, events) for a batch, u checked to be (B, m): a plug-in's wrong
    shape would otherwise broadcast silently, or fail deep in the runner. A u finite at no
    `live` point (B,) is a broken controller, not a batch of singular points, and fails
    the run as a raising one does; at some points only, those points diverge. A planning
    controller (`predicts`) is given the `model` of the plant too, where there is one."""
    planning = () if model is None else (model,)
    u = controller.command(e, J, f, limits, *planning)
    u, events = u if isinstance(u, tuple) else (u, None)
    u = np.asarray(u)
    if u.shape != (len(e), m):
        raise ValueError(
            f"command returned u of shape {u.shape}; expected ({len(e)}, {m}): "
            f"(points, inputs {', '.join(inputs)})"
        )
    if _no_finite_row(u, live):
        raise ValueError(f"command returned no finite u at any of the {live.sum()} points")
    return u, events


class Failures:
    """Which simulations diverged, and why: the first reason of each is kept."""

    def __init__(self, n: int):
        self.diverged = np.zeros(n, dtype=bool)
        self.reason = np.full(n, "", dtype=object)
        self.count = 0

    def mark(self, where: np.ndarray, reason) -> None:
        """Mark `where` (B,) diverged with `reason` (str or per point), unless already."""
        new = where & ~self.diverged
        if new.any():
            self.reason[new] = reason if isinstance(reason, str) else np.asarray(reason)[new]
            self.diverged |= new
            self.count = int(self.diverged.sum())


def _warning_reason(before: np.ndarray, now: np.ndarray) -> np.ndarray:
    """Per simulation, the MuJoCo warning whose count rose the most."""
    return np.array(
        [
            f"MuJoCo warning {WARNING_NAMES.get(int(i), int(i))}"
            for i in np.argmax(now - before, axis=1)
        ],
        dtype=object,
    )


@jit
def _stepped_cleanly(counts, before, qpos) -> bool:
    """Whether a step left every MuJoCo warning count (B, k) as it was `before` and every
    qpos (B, nq) finite: one pass over the batch for the usual case."""
    for p in range(counts.shape[0]):
        for i in range(counts.shape[1]):
            if counts[p, i] != before[p, i]:
                return False
        for i in range(qpos.shape[1]):
            if not np.isfinite(qpos[p, i]):
                return False
    return True


def _closed_loop(
    system: System,
    controller: BaseController,
    episode: Episode,
    x0: np.ndarray,
    *,
    points: np.ndarray,
    model_values: ModelValues | None,
    nthread: int,
    bar: tqdm | None,
    observer: Observer | None,
) -> Rollout:
    """One lane of a run: `episode` from the starts x0 in one Batch on `nthread` threads;
    `points` are the starts' global indices (for their sensing noise), `model_values`
    their model parameters; `bar`, if given, shows its progress."""
    target, tolerance, sensing = episode.target, episode.tolerance, episode.sensing
    steps, sampled = episode.steps, episode.sampled
    B, n = x0.shape[0], system.n
    model = system.model
    hold = sensing.hold_steps(system.dt)
    # sample-major while it fills: a sample is one contiguous write, not one per point
    trajectory = np.full((len(sampled), B, n), np.nan, dtype=np.float32)
    sample = 0

    batch = Batch(model, B, nthread=nthread)
    if model_values is not None:  # before the reset: set_const may move the data
        model_values.apply(batch)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0)
    batch.forward()
    # views of the Batch's own memory, which stays where it is: bound once, not per step
    ctrl, force, velocity = batch.ctrl, batch.actuator_force, batch.actuator_velocity
    qpos, warning_counts = batch.qpos, batch.warning[:, :, 1]
    # the force each actuator can give at its speed (a motor's falls with it), from each
    # simulation's own force range and motor constants where they are swept
    envelope = ForceEnvelope.of(
        model, batch.expanded("actuator_forcerange"), batch.expanded("actuator_gainprm")
    )

    maps = {
        "actuator_map": lambda: system.actuator_map(batch, sensor.rate_noise()),
        "control_range": lambda: system.control_range(batch),
        "range_barrier": lambda: system.range_barrier(batch),
    }

    def actuation() -> tuple:
        """G, c, the control range (B, nu, 2) and the InputLimits they make, now: each map
        as read once per episode where it cannot change with the state (`fixed`)."""
        now = (fixed[k] if k in fixed else read() for k, read in maps.items())
        (G, c), ctrlrange, barrier = now
        return G, c, ctrlrange, InputLimits(G, c, ctrlrange[..., 0], ctrlrange[..., 1], barrier)

    warnings = warning_counts.copy()  # zero after the reset: any is a failure
    failures = Failures(B)
    scored = np.zeros(B, dtype=bool)  # judged and stopped, not failed
    scored_at = np.full(B, -1)  # the step of the scored state
    landing = np.full(B, "", dtype=object)  # why a scored state fails whatever its error
    stopped = failures.diverged  # diverged or scored: no longer stepped
    failures.mark(~np.isfinite(x0).all(axis=-1), "non-finite initial state")
    if warnings.any():
        failures.mark(warnings.any(axis=1), _warning_reason(np.zeros_like(warnings), warnings))
    seen = failures.count
    alive_ids = np.flatnonzero(~failures.diverged) if seen else None  # None: all, fast path
    sensor = Measurement(system, sensing, points)
    # each map that cannot change with the state (System.varies_with_state) read once per
    # episode, the others at every command; all of them once where none changes
    fixed = {k: read() for k, read in maps.items() if not system.varies_with_state(k)}
    constant = actuation() if len(fixed) == len(maps) else None
    tracker = Tracker(B, tolerance, system.dt, steps)
    command = np.zeros((B, model.nu))
    fault = None  # the controller's failure, if it fails as a whole
    # a planner's model of the plant: one per episode, which carries its last plan
    # (getattr: the runner also runs command-only objects, such as the ceiling's follower)
    planner = getattr(controller, "predicts", False)
    period, ends = hold * system.dt, steps * system.dt  # the episode ends with its last step
    plant = system.prediction(batch, target, period, ends) if planner else None

    for k in range(steps + 1):
        diverged = failures.diverged
        obs = system.observe(batch)
        e = system.error(target, obs.x)
        measured = system.measure(e)
        tracker.observe(k, measured)
        ends = system.scored(batch)
        if ends is not None:
            new = ends & ~scored & ~diverged
            if new.any():  # held from here: a frozen state keeps its measures
                scored |= new
                scored_at[new] = k
                why = system.scored_failure(batch)
                if why is not None:
                    landing[new] = why[new]
                alive_ids = np.flatnonzero(~(failures.diverged | scored))
        stopped = failures.diverged | scored
        if k == sampled[sample]:
            tracker.sample(k, measured)
        if observer is not None:
            observer(k, batch, diverged.copy())
        if k == sampled[sample]:
            trajectory[sample] = system.to_display(obs.x)
            trajectory[sample, diverged] = np.nan
            sample = min(sample + 1, len(sampled) - 1)
        if k == steps or stopped.all():
            if k < steps:  # all stopped early: each state holds to the end, as it would
                # in a bigger batch with others still running, so that the records do not
                # depend on the company a point keeps (lanes, chunks)
                tracker.hold(k, measured, None if not scored.any() else ~stopped)
                later = np.flatnonzero(sampled > k)
                for j in later:
                    tracker.sample(int(sampled[j]), measured)
                held = system.to_display(obs.x)
                held[diverged] = np.nan
                trajectory[later] = held.astype(np.float32)
            break

        sensor.record(obs)
        if k % hold == 0:  # a new command; held until the next update
            sensed = sensor.read()
            G, c, ctrlrange, limits = constant or actuation()
            with np.errstate(all="ignore"):
                try:  # a controller that raises fails its own run, not the sweep
                    u, events = checked_command(
                        controller,
                        e if sensed.x is obs.x else system.error(target, sensed.x),
                        sensed.J,
                        sensed.f,
                        limits,
                        len(system.input_names),
                        system.input_names,
                        ~stopped,
                        plant,
                    )
                    if events is not None:
                        tracker.count(events, failures.diverged)
                except Exception as err:
                    fault = (
                        f"controller {controller.name} failed: {type(err).__name__}: "
                        + " ".join(str(err).split())
                    )
                    failures.mark(~failures.diverged, fault)
                    break
                # ctrl_saturated: an actuator at its control bound (where limiting put it,
                # or where the controller chose to be), fixed until the next command
                command, ctrl_saturated, finite = actuator_commands(
                    G, u, c, ctrlrange, episode.limiting, sensed.J, sensed.f, stopped
                )
            if not finite.all():  # zeroed, and failed
                failures.mark(~finite, "non-finite command (e.g. a singular J)")
        ctrl[:] = command
        system.before_step(batch)
        try:
            batch.step(ids=alive_ids, stage=system.observe_stage)
        except mujoco.batch.SimulationError as err:
            reason = np.full(B, "", dtype=object)
            for i in err.ids:  # the rare path: a Python loop over the failed ones only
                reason[i] = f"MuJoCo error: {batch.error(int(i))}"
            failures.mark(reason != "", reason)
        if not _stepped_cleanly(warning_counts, warnings, qpos):  # the rare path
            now = warning_counts
            rose = (now > warnings).any(axis=-1)
            if rose.any():
                failures.mark(rose, _warning_reason(warnings, now))
            warnings = now.copy()
            if not np.isfinite(qpos).all():
                failures.mark(~np.isfinite(qpos).all(axis=-1), "non-finite state")
        if failures.count != seen:  # step only the live ones from now on
            seen = failures.count
            alive_ids = np.flatnonzero(~(failures.diverged | scored))

        # Saturated: at a control bound, or on the force envelope at the actuators' speed
        # (force and velocity both of the state the step started from).
        stopped = failures.diverged | scored
        tracker.actuate(ctrl_saturated, force, velocity, stopped, envelope)
        stop = system.at_stop(batch)
        if stop is not None:
            tracker.at_stop(stop & ~stopped)
        if bar is not None and k % 200 == 199:  # per step would cost more than physics
            bar.update(k + 1 - bar.n)

    records = tracker.records(measured, failures.diverged, np.where(scored, scored_at, -1))
    unreachable = np.asarray(system.unreachable(x0, target)).astype(str)
    records["converged"] &= unreachable == ""  # held by nothing: reported, not converged
    records["converged"] &= landing == ""
    records["time_to_converge"][landing != ""] = np.nan
    records["time_to_converge"][unreachable != ""] = np.nan
    records["failure"] = failures.reason.astype(str)
    records["unreachable"] = unreachable
    records["scored_failure"] = landing.astype(str)
    records["null_drift"] = system.null_drift(x0, target)  # what no input cancels
    records["final_state"] = np.where(failures.diverged[:, None], np.nan, system.to_display(obs.x))
    trajectory = np.ascontiguousarray(trajectory.transpose(1, 0, 2))  # (B, R, n)
    return Rollout(records, sampled * system.dt, trajectory, fault)
