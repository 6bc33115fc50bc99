"""A planning controller's model of the plant: the system's own kinematics, `xdot = f + J(x)
u`, over the points of a batch and the samples of each (nsa.control.mpc).

The drift is held at what the controller measures now (known or estimated, as the
benchmark's sensing gives it): a controller reads only what a sensor gives, and a current
field ahead of the robot is not one. J follows the predicted state, which is what lets a
plan see the way out of the null space of J+ that no instantaneous law can: turning
changes J.

A model is bound to a target and to the time between commands, and made once per episode.
Its plan states are opaque to the planner, which only starts them from an error, asks their
error, J and drift, and advances them; a model whose input limits move with its state
(`limits_vary`: a joint nearing its stop) also gives the limits at each predicted state.
This module's `StateKinematics` is the model of every system whose J depends on the
control state alone (System.jacobian) and whose error is the difference x_d - x (angles
wrapped); nsa.systems.momentum_prediction is the free-floating robots'.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from nsa.core.linalg import bmv


class PlanState(NamedTuple):
    """Predicted states x (N, n) and the drift f (N, n) each is held at."""

    x: np.ndarray
    f: np.ndarray


class PlantModel:
    """What every model holds: its system and the simulations of its points (`sim`, None
    for a model of the kinematics alone), the target, the time between commands, when the
    episode `ends` (s on the simulations' clock), the planner's memory, and when each
    point's run is predicted to be scored. Subclasses give the plan states (start, state,
    error, jacobian, drift, advance)."""

    # Whether the input limits move with the predicted state; a model where they do also
    # gives `limits(s, now)`. By default the limits measured now hold over the whole plan.
    limits_vary = False

    def __init__(self, system, sim, target: np.ndarray, period: float, ends: float = np.inf):
        self.system, self.sim = system, sim
        self.target = np.asarray(target, dtype=float)[: system.n]
        self.period = float(period)  # s between the controller's commands
        self.ends = float(ends)
        # What a planner carries from one command to the next (its last plan, per point):
        # the runner makes one model per episode, so it starts empty with each.
        self.memory: dict = {}

    def time_left(self) -> np.ndarray | None:
        """(B,) s until each point's run is predicted to be scored (System.time_to_score),
        None where the runs end at the horizon or there is no simulation to tell from."""
        return None if self.sim is None else self.system.time_to_score(self.sim)

    def judged_at_score(self, left: np.ndarray) -> np.ndarray:
        """(B,) whether each run, scored `left` (B,) s from now (time_left), is scored
        before its episode ends: then its error there is what it is judged by. Where the
        episode ends first (a flight that lands after the horizon), the run is judged
        at the end by the rule of every other run."""
        return self.sim.time + left < self.ends


class StateKinematics(PlantModel):
    """xdot = f + J(x) u for a system with `jacobian(x)` and a difference error map: J's
    state moves over a plan, the actuators' ranges do not."""

    def start(self, e: np.ndarray, f: np.ndarray, copies: int) -> PlanState:
        """`copies` plan states per point (N = B copies, point-major) at the state whose
        error is e (B, n), with the drift f (B, n)."""
        x = self.target - e  # the difference inverted: e = x_d - x, angles up to 2 pi
        return PlanState(np.repeat(x, copies, axis=0), np.repeat(f, copies, axis=0))

    def state(self, s: PlanState) -> np.ndarray:
        """The predicted control states x (N, n)."""
        return s.x

    def error(self, s: PlanState) -> np.ndarray:
        return self.system.error(self.target, s.x)

    def jacobian(self, s: PlanState) -> np.ndarray:
        return self.system.jacobian(s.x)

    def drift(self, s: PlanState) -> np.ndarray:
        return s.f

    def advance(self, s: PlanState, J: np.ndarray, u: np.ndarray, h: float) -> PlanState:
        """One Euler step of h seconds under inputs u (N, m), J (N, n, m) at s."""
        return PlanState(s.x + h * (s.f + bmv(J, u)), s.f)
