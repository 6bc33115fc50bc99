"""The model work a start's search needs, offline and on board (docs/method.md, "What the
planners' budget buys"): the reachability ceiling's search (nsa.reachability: multiple
shooting from random paths on the momentum twin) at growing numbers of shots, against
the receding plans of plain MPC and NSA-MPC, as the benchmark's planners make them in
the closed loop on MuJoCo.

For each, per start: the paths run on a model (the twin's, or the planner's
`System.prediction`), the model steps they take, and how many starts are brought within
tolerance. The search counts the starts its twin path brings within tolerance (the
ceiling then replays those paths on MuJoCo); the planners count their runs on MuJoCo. A
twin step is 5 ms and a planner's model step is a knot's Euler step (12.5 ms on the
tailed robot): the two are alike in their work (the twin's tables, the attitude's step),
not in their length.

    python scripts/search_budget.py --benchmark jump_mpc --restarts 1 4 16 64 \
        --json results/tailed_robot/search_budget/jump_mpc.json
"""

import argparse
import json
import sys

import numpy as np

from nsa import reachability
from nsa.benchmark import benchmark_path, load_benchmark
from nsa.run.rollout import rollout
from nsa.systems import get_system


class Counted:
    """A model whose `run` or `advance` counts the paths and steps it computes."""

    def __init__(self, model):
        self.model, self.paths, self.steps = model, 0, 0

    def __getattr__(self, name):
        return getattr(self.model, name)

    def run(self, quat, q, momentum, knots, steps, *rest):  # the twin's
        self.paths += len(quat)
        self.steps += int(np.broadcast_to(steps, (len(quat),)).sum())
        return self.model.run(quat, q, momentum, knots, steps, *rest)

    def advance(self, s, J, u, h):  # a planner's model, one step of len(u) plans
        self.steps += len(u)
        return self.model.advance(s, J, u, h)


def search_work(system, benchmark, restarts: int, seed: int) -> dict:
    """The ceiling's search with `restarts` shots: per start its twin paths and steps, and
    the starts within tolerance on the twin."""
    p = reachability.problem(system, benchmark)
    twin = Counted(p.twin)
    budget = reachability.Budget(restarts=restarts)
    rng = np.random.default_rng(seed)
    _, cost = reachability.search(twin, *p[1:], budget, rng, False)
    B = len(cost)
    return {
        "restarts": restarts,
        "within_tolerance": int((cost < p.tolerance).sum()),
        "paths_per_start": twin.paths / B,
        "steps_per_start": twin.steps / B,
    }


def planner_work(system, benchmark, label: str, controller) -> dict:
    """`controller`'s closed loop on MuJoCo: per start its model steps and its paths (those
    steps over a path's: knots and tail, each of `substeps`), and its converged runs."""
    models = []

    def counted_prediction(*args, predict=system.prediction):
        models.append(Counted(predict(*args)))
        return models[-1]

    system.prediction = counted_prediction  # the runner asks the system for its model
    x0 = benchmark.initial_states(system)
    try:
        run = rollout(
            system, controller, x0, benchmark.target_state(system), benchmark.horizon,
            benchmark.tolerances(system), sensing=benchmark.sensing, progress=False,
            model_values=benchmark.model_values(system),
        )  # fmt: skip
    finally:
        del system.prediction
    steps = sum(m.steps for m in models) / len(x0)
    per_path = (controller.knots + controller.tail_knots) * controller.substeps
    return {
        "controller": label,
        "converged": int(np.sum(run.records["converged"])),
        "paths_per_start": steps / per_path,
        "steps_per_start": steps,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--system", default="tailed_robot")
    p.add_argument("--benchmark", default="jump_mpc", help="the planners' benchmark")
    p.add_argument("--restarts", type=int, nargs="+", default=[1, 4, 16, 64])
    p.add_argument("--controllers", nargs="+", default=["mpc", "nsa_mpc"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json")
    args = p.parse_args(argv)
    cls = get_system(args.system)
    planners = load_benchmark(benchmark_path(cls, args.benchmark))
    system = planners.make_system(cls)
    n = len(planners.initial_states(system))
    rows = []
    for restarts in args.restarts:
        rows.append(search_work(system, planners, restarts, args.seed))
        r = rows[-1]
        print(
            f"search, {restarts} shots: {r['within_tolerance']}/{n} within tolerance on the "
            f"twin; {r['paths_per_start']:.0f} paths, {r['steps_per_start']:.0f} twin steps "
            "a start", flush=True,
        )  # fmt: skip
    built = planners.build_controllers()
    for label in args.controllers:
        rows.append(planner_work(system, planners, label, built[label]))
        r = rows[-1]
        print(
            f"{label}: {r['converged']}/{n} converged on MuJoCo; {r['paths_per_start']:.0f} "
            f"paths, {r['steps_per_start']:.0f} model steps a start", flush=True,
        )  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"argv": sys.argv[1:] if argv is None else argv, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
