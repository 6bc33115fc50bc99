"""How far a planner's model of the plant (System.prediction) is from the simulated motion.

    python -m nsa.model_error [SYSTEM ...] [--horizon 1.0] [--starts 8] [--benchmark NAME]

From starts of a system's default benchmark (or the one named), an input held constant
(half of what each input may take alone within the limits, in a fixed random direction per
start) is run by the runner on the MuJoCo physics for `horizon` seconds (a planner's plan
and its tail are of that order), and predicted by the model from what the controller saw at
the start: its error and the drift it measured. Reports per measure the prediction's error
at the horizon beside how far the state moved: the model's error over a plan, what NSA-MPC
plans with (docs/method.md, "NSA-MPC").
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.control.limits import into_limits
from nsa.control.mpc import input_scale
from nsa.core.errors import BenchmarkError
from nsa.run.rollout import rollout
from nsa.systems import get_system, system_names

EULER_STEP = 0.002  # s: the prediction's integration step, far below a plan's knots


class HeldInput:
    """A command-only controller: at its first command, half of each input's admissible
    range along `direction` (B, m), held from then on. It is handed the model of the plant
    as a planner is (the runner makes it from the simulation), and starts the model's
    prediction from what it saw then."""

    name = "held_input"
    predicts = True

    def __init__(self, direction: np.ndarray):
        self.direction = direction
        self.u = self.start = self.model = self.limits = None

    def command(self, e, J, f, limits, model):
        if self.u is None:
            self.u = 0.5 * input_scale(limits, *self.direction.shape) * self.direction
            self.model, self.limits = model, limits
            self.start = model.start(e, f, 1)
        if model.limits_vary:  # scaled into them as the model scales it (prediction_error)
            return into_limits(self.u[:, None], limits)[:, 0]
        return self.u


def prediction_error(system, benchmark, x0: np.ndarray, horizon: float, seed: int = 0):
    """(error, moved), each (B, measures) in the measures' units: the model's prediction
    at `horizon` from the starts x0 against the physics, and the physics' own motion; NaN
    where the physics stopped the run before the horizon.
    Where the model's limits move with its state (a joint nearing its stop), the held
    input is scaled into them at each command on the physics and at each predicted state
    on the model, by one rule (a planner's knots are so scaled): the runner's own limiting
    keeps a command's drift-cancelling part, which no plan sends."""
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(len(x0), len(system.input_names)))
    held = HeldInput(direction / np.linalg.norm(direction, axis=1, keepdims=True))
    target = benchmark.target_state(system)
    run = rollout(system, held, x0, target, horizon, benchmark.tolerances(system), progress=False)
    simulated = system.to_internal(run.records["final_state"])
    model, s = held.model, held.start
    for _ in range(round(horizon / EULER_STEP)):
        u = held.u
        if model.limits_vary:
            u = into_limits(u[:, None], model.limits(s, held.limits))[:, 0]
        s = model.advance(s, model.jacobian(s), u, EULER_STEP)
    error = system.measure(system.error(simulated, model.state(s)))
    moved = system.measure(system.error(simulated, model.state(held.start)))
    # A run the physics stopped early (scored at a contact, or diverged) ended elsewhere
    # than at the horizon: nothing to compare.
    stopped = run.records["scored"] | run.records["diverged"]
    error[stopped] = moved[stopped] = np.nan
    return error, moved


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("systems", nargs="*", default=system_names())
    parser.add_argument("--horizon", type=float, default=1.0, help="s")
    parser.add_argument("--starts", type=int, default=8)
    parser.add_argument("--benchmark", help="a benchmark of each system (default: its default)")
    args = parser.parse_args(argv)
    try:
        for name in args.systems:
            cls = get_system(name)
            benchmark = load_benchmark(benchmark_path(cls, args.benchmark))
            system = benchmark.make_system(cls)
            if not system.predicts:
                print(f"{name}: no planning model (System.prediction)")
                continue
            starts = benchmark.initial_states(system)
            x0 = starts[np.unique(np.linspace(0, len(starts) - 1, args.starts).astype(int))]
            error, moved = prediction_error(system, benchmark, x0, args.horizon)
            cells = ", ".join(
                f"{m.name} error p50/max {np.nanmedian(error[:, j]):.3g}/"
                f"{np.nanmax(error[:, j]):.3g} {m.unit} of {np.nanmedian(moved[:, j]):.3g} moved"
                for j, m in enumerate(system.measures)
            )
            stopped = int(np.isnan(error[:, 0]).sum())
            early = f" ({stopped} of {len(x0)} runs stopped early, not compared)" if stopped else ""
            print(f"{name} over {args.horizon:g} s: {cells}{early}")
    except BenchmarkError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
