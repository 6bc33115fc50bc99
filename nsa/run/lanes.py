"""Lanes: how many sub-batches a rollout runs side by side, from what a step costs.

`nsa.run.rollout.rollout` runs a batch on several threads as lanes, each its own Batch, so
that one lane's controller numpy (under the GIL) overlaps another's physics
(`Batch.step` releases it). Lanes pay only where the physics is heavy enough:
`default_lanes` times a few steps of a copy of the system (`physics_step_us`) and picks
lanes or one Batch. The choice changes the speed only, never the outcome.
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from nsa.core.gl import import_mujoco
from nsa.systems import System
from nsa.systems.base import Batch

mujoco = import_mujoco()  # through the guard: a sweep must not need OpenGL

# The fewest starts a lane gets: below it, the per-step Python calls of another lane cost
# more than the overlap saves.
MIN_LANE_POINTS = 64
# The least time a simulation step takes (physics_step_us) where lanes pay. The lanes'
# numpy runs in turn under the GIL, each lane's as many numpy calls as one Batch's, so
# lanes only pay where the physics they overlap is heavy. The bound lies between the
# systems they slow down and those they speed up; docs/scaling.md ("Both cores in one
# process: lanes") cites the speed runs (speed/bench_rollout.py) that chose it.
MIN_LANE_STEP_US = 4.0
PROBE_POINTS, PROBE_STEPS = 32, 10


def default_lanes(system: System, x0: np.ndarray, threads: int) -> int:
    """One lane per thread where every lane gets at least MIN_LANE_POINTS starts and a
    simulation step costs at least MIN_LANE_STEP_US (measured: physics_step_us), else one.
    A timing may pick either way near the bound; the outcome is the same."""
    lanes = max(1, min(threads, len(x0) // MIN_LANE_POINTS))
    if lanes > 1 and physics_step_us(system, x0) < MIN_LANE_STEP_US:
        return 1
    return lanes


def physics_step_us(system: System, x0: np.ndarray) -> float:
    """What one simulation step costs, in microseconds: a Batch on one thread stepping
    PROBE_POINTS of the starts PROBE_STEPS times, at rest (controls zero), warmed up."""
    finite = np.flatnonzero(np.isfinite(x0).all(axis=-1))  # the others fail at once
    if not len(finite):
        return math.inf
    pick = np.linspace(0, len(finite) - 1, min(PROBE_POINTS, len(finite))).astype(int)
    starts = x0[finite[pick]]
    probe = copy.copy(system)  # set_state may keep views of its Batch, as a lane's copy
    batch = Batch(system.model, len(starts), nthread=1)
    try:
        batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        probe.set_state(batch, starts)
        batch.forward()
        batch.step(nstep=2)
        start = time.perf_counter()
        batch.step(nstep=PROBE_STEPS)
    except Exception:  # a start that fails fails in the rollout itself, reported there
        return math.inf
    return (time.perf_counter() - start) / (PROBE_STEPS * len(starts)) * 1e6
