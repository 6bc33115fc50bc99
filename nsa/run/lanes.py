"""Lanes: how many sub-batches a rollout runs side by side.

`nsa.run.rollout.rollout` runs a batch on several threads as lanes, each its own Batch, so
that one lane's Python between the steps (under the GIL) overlaps another's physics
(`Batch.step` releases it). Each lane pays the calls of a step once, whatever its size, so
lanes pay where each lane has enough simulations for its physics to cover them. The
choice changes the speed only, never the outcome.
"""

from __future__ import annotations

# The fewest starts a lane gets. A lane pays a step's calls once whatever its size, and a
# lane of this many simulations of the lightest physics of the five systems (the underwater
# vehicles') steps long enough to cover another lane's calls; heavier physics covers them
# with fewer. docs/scaling.md ("Both cores in one process: lanes") gives the speed runs
# that set it.
MIN_LANE_POINTS = 64


def default_lanes(starts: int, threads: int) -> int:
    """One lane per thread where every lane gets at least MIN_LANE_POINTS of the `starts`,
    else as many as do (one at the least)."""
    return max(1, min(threads, starts // MIN_LANE_POINTS))
