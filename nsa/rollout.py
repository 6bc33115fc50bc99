"""The one closed loop for every system: a whole grid in lockstep in one `mujoco.batch.Batch`.

Each physics step: read the state, compute the control, write `ctrl`, step. No Python loop
runs over simulations. A simulation that goes unstable (a non-finite state or command, a
MuJoCo warning, a `SimulationError`) is marked diverged and stops; the others go on.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Callable

import mujoco
import mujoco.batch
import numpy as np
from tqdm import tqdm

from nsa.control import Controller
from nsa.metrics import Tracker
from nsa.systems import System


@dataclass
class Rollout:
    """The outcome of one controller over a set of initial states."""

    records: dict[str, np.ndarray]  # per point, see metrics.Tracker.records
    times: np.ndarray  # (R,) times of the recorded samples
    trajectory: np.ndarray  # (B, R, n) float32, decimated states in file units (degrees)


def limit_controls(ctrl: np.ndarray, ctrlrange: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale each command vector (B, nu) uniformly into the actuators' ctrlrange (nu, 2).

    A common scale keeps the direction of the commanded input, where per-actuator clipping
    would change it. Returns the limited controls and whether each was scaled down.
    """
    lo, hi = ctrlrange[:, 0], ctrlrange[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(ctrl > 0, hi / ctrl, np.where(ctrl < 0, lo / ctrl, np.inf))
    scale = np.minimum(1.0, room.min(axis=-1))
    return ctrl * scale[:, None], scale < 1.0


def rollout(
    system: System,
    controller: Controller,
    x0: np.ndarray,
    target: np.ndarray,
    horizon: float,
    tolerance: np.ndarray,
    *,
    record_samples: int = 400,
    record_mb: float = 64.0,
    nthread: int = 0,
    progress: bool = True,
    desc: str | None = None,
    observer: Callable[[int, mujoco.batch.Batch], None] | None = None,
) -> Rollout:
    """Run `controller` on `system` from every row of x0 (B, n) for `horizon` seconds.

    States are recorded every few steps: at most `record_samples` per simulation and at
    most `record_mb` megabytes in all, whichever is coarser. `observer(k, batch)`, if given,
    sees the batch after every step k (k = 0 before the first), e.g. to render frames.
    """
    if not (math.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be positive and finite, got {horizon}")
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    B, n = x0.shape
    if n != system.n:
        raise ValueError(f"{system.name}: initial states need {system.n} components, got {n}")
    model = system.model
    steps = max(1, round(horizon / system.dt))
    every = max(
        math.ceil((steps + 1) / record_samples),
        math.ceil((steps + 1) * B * n * 4 / (record_mb * 2**20)),
    )
    sampled = np.unique(np.r_[np.arange(0, steps + 1, every), steps])  # the end included
    trajectory = np.full((B, len(sampled), n), np.nan, dtype=np.float32)
    sample = 0

    batch = mujoco.batch.Batch(model, B, nthread=nthread)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0)
    batch.forward()
    ctrl, force, velocity = batch.ctrl, batch.actuator_force, batch.actuator_velocity
    ctrlrange = np.where(model.actuator_ctrllimited[:, None], model.actuator_ctrlrange,
                         [-np.inf, np.inf])
    force_limit = np.where(model.actuator_forcelimited[:, None], model.actuator_forcerange,
                           [-np.inf, np.inf])
    warnings = batch.warning[:, :, 1].sum(axis=1)  # zero after the reset: any is a failure

    tracker = Tracker(B, tolerance, system.dt)
    diverged = warnings > 0
    n_diverged = diverged.sum()
    alive_ids = np.flatnonzero(~diverged) if n_diverged else None  # None: all, fast path

    bar = tqdm(total=steps, desc=desc or controller.name, disable=not progress,
               file=sys.stderr, mininterval=0.5, unit="step")
    for k in range(steps + 1):
        obs = system.observe(batch)
        e = system.error(target, obs.x)
        measured = system.measure(e)
        tracker.observe(k, measured)
        if observer is not None:
            observer(k, batch)
        if k == sampled[sample]:
            trajectory[:, sample] = system.to_display(obs.x)
            sample = min(sample + 1, len(sampled) - 1)
        if k == steps or n_diverged == B:
            break

        with np.errstate(all="ignore"):
            u = controller.command(e, obs.J, obs.f)
            command, scaled = limit_controls(system.actuator_controls(u), ctrlrange)
        bad = ~np.isfinite(command).all(axis=1)
        command[bad | diverged] = 0.0
        ctrl[:] = command
        try:
            batch.step(ids=alive_ids)
        except mujoco.batch.SimulationError as err:
            diverged[err.ids] = True
        now = batch.warning[:, :, 1].sum(axis=1)
        diverged |= bad | (now > warnings) | ~np.isfinite(batch.qpos).all(axis=1)
        warnings = now
        if diverged.sum() != n_diverged:  # step only the live ones from now on
            n_diverged = diverged.sum()
            alive_ids = np.flatnonzero(~diverged)

        at_force_limit = ((force <= force_limit[:, 0]) | (force >= force_limit[:, 1])).any(axis=1)
        power = np.where(diverged, 0.0, np.abs(force * velocity).sum(axis=1))
        tracker.actuate((scaled | at_force_limit) & ~diverged, power)
        if k % 200 == 199:  # a bar update per step would cost more than the physics
            bar.update(k + 1 - bar.n)
    bar.update(steps - bar.n)
    bar.close()

    records = tracker.records(measured, diverged)
    records["final_state"] = np.where(diverged[:, None], np.nan, system.to_display(obs.x))
    return Rollout(records, sampled * system.dt, trajectory)
