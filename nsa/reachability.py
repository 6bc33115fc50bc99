"""`python -m nsa.reachability SYSTEM BENCHMARK`: which starts of a benchmark any input path
can bring to its target, under the benchmark's own rule: the reachability ceiling that every
controller's convergence is read against (nsa.benchmark.ceiling).

For every start, an open-loop planner with full knowledge searches paths of the steering
joints' angles on the momentum twin (nsa.systems.momentum_twin: the servos' speed ranges,
the stop rule and their braking built in), over `knots` joint-angle vertices, one due at
the end of each equal part of the plan: to the horizon, or to the predicted touchdown where
the benchmark scores a landing (plan_steps). It is multiple shooting: from random paths, a
damped Gauss-Newton descent (Levenberg-Marquardt) drives the error at the plan's end to
zero, batched over starts, with fresh shots for the starts not yet solved; a path's cost is
its angle to the target at its end, as the benchmark's rule judges, and a landing's tail
must end clear of the floor (System.landing_clearance). Each start's best path
is then replayed on MuJoCo through the suite's own runner (rollout), by a follower that
commands the path's rates plus a pull towards its joint angles, and scored as every
controller is: `reached` is that score, not the twin's.

It plans for a free-floating robot steered by two joints whose setup has a `height` and a
`climb` (the tailed robot). The ceiling is a lower bound on what is reachable (a start no
path was found from may still be reachable): the starts that any of its runs reached.
`--study` shows how it grows with the budget: the restarts doubled up to the committed
budget's, then its iterations and its knots doubled, each run's count with that of all
runs so far.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, replace
from datetime import UTC, datetime
from typing import NamedTuple

import numpy as np

from nsa.benchmark import Benchmark, benchmark_path, load_benchmark
from nsa.benchmark import ceiling as ceilings
from nsa.core import provenance
from nsa.core.errors import BenchmarkError
from nsa.run.results import command_line, write_atomic
from nsa.run.rollout import rollout
from nsa.systems import get_system, so3
from nsa.systems.momentum_twin import MomentumTwin, placed, start_momentum, start_quat

TWIN_DT = 0.005  # s: the twin's step (the tail turns at most 3 deg in one)
SOLVED = 0.25  # a start is solved when the twin's angle is below this share of tolerance
PROBE = 1e-4  # the finite-difference step on a vertex, as a fraction of the half range
STEPS = (1.0, 0.5, 0.25, 0.125)  # the line search's fractions of the Gauss-Newton step
DAMPING = 1e-2  # rad^2: Levenberg-Marquardt's damping, to start with
STUDY_FIRST_RESTARTS = 4  # the study's smallest number of shots
SHOT_VERTICES = 4  # a shot's random path: this many uniform vertices, linear between
CLEARANCE = 0.01  # m: a landing's tail clear of the floor by this much, standing level
CLEARANCE_WEIGHT = 10.0  # rad per m of clearance short: 1 cm weighs as 6 deg of attitude
FOLLOW_TIME = 0.025  # s: the follower pulls joint-angle errors in at this time constant


@dataclass(frozen=True)
class Budget:
    """The planner's budget per start: path vertices, Gauss-Newton iterations per
    shot, shots from fresh random paths."""

    knots: int = 8
    iterations: int = 40
    restarts: int = 16

    def doubled(self, axis: str) -> Budget:
        return replace(self, **{axis: 2 * getattr(self, axis)})


AXES = ("knots", "iterations", "restarts")


def random_paths(rng, n: int, knots: int) -> np.ndarray:
    """n random paths (n, 2 knots) in [-1, 1]: SHOT_VERTICES uniform vertices spread over
    the knots' times, linear between them, so a shot's path is as wild whatever the knots."""
    vertices = rng.uniform(-1.0, 1.0, (n, SHOT_VERTICES, 2))
    at = np.linspace(0.0, SHOT_VERTICES - 1, knots)
    i = np.minimum(at.astype(int), SHOT_VERTICES - 2)
    w = (at - i)[None, :, None]
    return ((1 - w) * vertices[:, i] + w * vertices[:, i + 1]).reshape(n, 2 * knots)


def search(twin, quat, q, momentum, target, tolerance, steps, landing, budget, rng, progress):
    """The best path vertices (B, K, 2) rad and their twin costs (B,) rad from every start,
    each path `steps` (B,) long and, where it ends in a `landing` (B,), with its tail
    CLEARANCE clear of the floor there (a path short of it costs pi more):
    multiple shooting, each shot a damped Gauss-Newton descent (Levenberg-Marquardt) of the
    end's error rotation vector and clearance shortfall over the vertices from a random
    path, with a line search, the Jacobian by forward differences; later shots only for
    the starts not yet solved."""
    B, K = len(quat), budget.knots
    D = 2 * K
    lo, hi = twin.lo, twin.hi

    def angles(z):  # vertices (P, K, 2) rad of z (P, D) in [-1, 1] across the joints' ranges
        return (lo + hi) / 2 + z.reshape(-1, K, 2) * (hi - lo) / 2

    def run(which, z):  # costs (P,) and residuals (P, 4) of vertices z (P, D) in [-1, 1]
        reps = len(z) // len(which)
        cost, final, clear, _, _ = twin.run(
            np.repeat(quat[which], reps, 0),
            np.repeat(q[which], reps, 0),
            np.repeat(momentum[which], reps, 0),
            angles(z),
            np.repeat(steps[which], reps),
            TWIN_DT,
            target,
        )
        short = np.where(np.repeat(landing[which], reps), np.maximum(CLEARANCE - clear, 0), 0)
        return cost + np.pi * (short > 0), np.c_[final, CLEARANCE_WEIGHT * short]

    best = np.zeros((B, D))
    best_cost = np.full(B, np.inf)
    for shot in range(budget.restarts):
        todo = np.flatnonzero(best_cost >= SOLVED * tolerance)
        if not len(todo):
            break
        z = random_paths(rng, len(todo), K)
        cost, r = run(todo, z)
        damping = np.full(len(todo), DAMPING)
        for it in range(budget.iterations):
            n = len(todo)
            probes = np.repeat(z[:, None], D, axis=1) + PROBE * np.eye(D)
            _, rp = run(todo, probes.reshape(-1, D))
            Jac = (rp.reshape(n, D, 4) - r[:, None]).transpose(0, 2, 1) / PROBE  # (n, 4, D)
            JJ = Jac @ Jac.transpose(0, 2, 1) + damping[:, None, None] * np.eye(4)
            step = -np.einsum("nkd,nk->nd", Jac, np.linalg.solve(JJ, r[..., None])[..., 0])
            tries = np.clip(z[:, None] + np.array(STEPS)[:, None] * step[:, None], -1.0, 1.0)
            tc, tr = run(todo, tries.reshape(-1, D))
            tc, tr = tc.reshape(n, len(STEPS)), tr.reshape(n, len(STEPS), 4)
            pick = np.argmin(tc, axis=1)
            rows = np.arange(n)
            better = tc[rows, pick] < cost
            z[better] = tries[rows[better], pick[better]]
            cost[better] = tc[rows[better], pick[better]]
            r[better] = tr[rows[better], pick[better]]
            damping = np.where(better, np.maximum(damping / 3, 1e-9), damping * 10)
            improved = cost < best_cost[todo]
            best[todo[improved]] = z[improved]
            best_cost[todo[improved]] = cost[improved]
            going = cost >= SOLVED * tolerance  # the solved leave the shot
            todo, z, cost, r, damping = todo[going], z[going], cost[going], r[going], damping[going]
            if not len(todo):
                break
            if progress:
                solved = int((best_cost < tolerance).sum())
                print(
                    f"\r  shot {shot + 1}/{budget.restarts}, iteration {it + 1}/"
                    f"{budget.iterations}: {solved}/{B} within tolerance on the twin ",
                    end="",
                    file=sys.stderr,
                )
    if progress:
        print(file=sys.stderr)
    return angles(best), best_cost


class PathFollower:
    """Replays planned joint paths (B, S + 1, 2) and rates (B, S, 2) on the twin's step:
    each command the path's rate plus (path angle - joint angle) / FOLLOW_TIME, the joint
    angles read by the observer (the servos' own encoders)."""

    name = "planned path"

    def __init__(self, system, qs: np.ndarray, us: np.ndarray):
        self.system, self.qs, self.us = system, qs, us
        self.k, self.q = 0, qs[:, 0]

    def observe(self, k: int, batch, diverged: np.ndarray) -> None:
        self.k, self.q = k, batch.qpos[:, self.system.stops.qpos].copy()

    def command(self, e, J, f, limits=None) -> np.ndarray:
        S = self.us.shape[1]
        s = min(self.k * self.system.dt / TWIN_DT, S)
        i = min(int(s), S - 1)
        path = self.qs[:, i] + (s - i) * (self.qs[:, i + 1] - self.qs[:, i])
        return self.us[:, i] + (path - self.q) / FOLLOW_TIME


def plan_steps(system, benchmark: Benchmark, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each start's plan length in twin steps, and whether it ends in a landing: to the
    horizon, or to its touchdown where that comes first (a scored benchmark), when the
    COM, in free fall from the start, is as high above the floor as it is standing level
    on its foot."""
    horizon = np.full(len(x0), benchmark.horizon)
    level = np.array(x0)
    level[:, : system.n] = 0.0
    level[:, system.n + system.setup_names.index("height")] = 0.0
    height, standing = com_height(system, x0), com_height(system, level)
    climb = system.setup(x0)[:, system.setup_names.index("climb")]
    g = float(np.linalg.norm(system.model.opt.gravity))
    fall = np.maximum(height - standing, 0.0)
    touchdown = (climb + np.sqrt(climb**2 + 2 * g * fall)) / g
    steps = np.floor(np.minimum(horizon, touchdown) / TWIN_DT + 1e-9).astype(int)
    return steps, touchdown < horizon


def com_height(system, x0: np.ndarray) -> np.ndarray:
    """The height (B,) of the robot's centre of mass at each start x0."""
    return np.array(placed(system, x0).subtree_com[:, system.attitude.layout.root, 2])


class Problem(NamedTuple):
    """What the search plans from, per start: the twin, the attitude (B, 4), the steering
    joints (B, 2) and the angular momentum (B, 3) at the start, the target quaternion (4,),
    the tolerance (rad), the plan's twin steps (B,) and whether it ends in a landing (B,)."""

    twin: MomentumTwin
    quat: np.ndarray
    q: np.ndarray
    momentum: np.ndarray
    target: np.ndarray
    tolerance: float
    steps: np.ndarray
    landing: np.ndarray


def problem(system, benchmark: Benchmark) -> Problem:
    """The search's problem from the benchmark's starts, target and tolerance."""
    x0 = benchmark.initial_states(system)
    setup = system.setup(x0)
    if not np.allclose(setup[:, 2], setup[0, 2]):  # the tables hold the leg as at start 0
        raise BenchmarkError(
            f"{benchmark.name}: the planner needs one leg compression for all starts"
        )
    return Problem(
        MomentumTwin.of(system, x0[0]),
        start_quat(x0),
        setup[:, :2].copy(),
        start_momentum(system, x0),
        so3.rotvec_to_quat(benchmark.target_state(system)[None, :3])[0],
        float(np.deg2rad(benchmark.tolerance["orientation"])),
        *plan_steps(system, benchmark, x0),
    )


def plan(
    system, benchmark: Benchmark, budget: Budget, seed: int = 0, progress: bool = True
) -> dict:
    """The ceiling of `benchmark` on `system`: per start the twin's angle (rad) and whether the
    replayed path converges by the benchmark's rule."""
    x0 = benchmark.initial_states(system)
    p = problem(system, benchmark)
    rng = np.random.default_rng(seed)
    knots, cost = search(*p, budget, rng, progress)
    _, _, _, qs, us = p.twin.run(p.quat, p.q, p.momentum, knots, p.steps, TWIN_DT, p.target, True)
    follower = PathFollower(system, qs, us)
    replayed = rollout(
        system,
        follower,
        x0,
        benchmark.target_state(system),
        benchmark.horizon,
        benchmark.tolerances(system),
        sensing=benchmark.sensing,
        progress=progress,
        desc="replay on MuJoCo",
        observer=follower.observe,
        model_values=benchmark.model_values(system),
    )
    return {"twin_angle": cost, "reached": replayed.records["converged"]}


def study_budgets(budget: Budget) -> list[Budget]:
    """The convergence study: restarts doubling from STUDY_FIRST_RESTARTS up to the
    committed budget's, then with its iterations doubled, then its knots doubled."""
    ladder = [budget.restarts]
    while ladder[0] // 2 >= STUDY_FIRST_RESTARTS:
        ladder.insert(0, ladder[0] // 2)
    rungs = [replace(budget, restarts=r) for r in ladder]
    return rungs + [budget.doubled("iterations"), budget.doubled("knots")]


def ceiling_file(
    system, benchmark: Benchmark, budget: Budget, seed: int, study: bool, progress: bool, argv
) -> dict:
    """The ceiling's data (nsa.benchmark.ceiling): the starts reached by any run, the committed
    budget's and, with `study`, those of study_budgets, each count given with the union's."""
    provenance.git_commit()  # the code that plans: read before it runs
    reached = np.zeros(len(benchmark.initial_states(system)), dtype=bool)
    angle = np.full(len(reached), np.inf)
    counts = []
    for run in study_budgets(budget) if study else [budget]:
        if progress:
            print(f"planning with {run}", file=sys.stderr)
        found = plan(system, benchmark, run, seed, progress)
        reached |= found["reached"]
        angle = np.minimum(angle, found["twin_angle"])
        counts.append(
            {
                "budget": asdict(run),
                "converged": int(found["reached"].sum()),
                "union": int(reached.sum()),
            }
        )
    return {
        "system": system.name,
        "benchmark": benchmark.name,
        "task_sha256": ceilings.task_sha256(system, benchmark),
        "planner": {
            "method": "multiple shooting (Levenberg-Marquardt) over joint-angle vertices "
            "on the momentum twin, replayed on MuJoCo",
            **asdict(budget),
            "twin_dt": TWIN_DT,
            "seed": seed,
            "runs": len(counts),
        },
        "n": int(len(reached)),
        "converged": int(reached.sum()),
        "converged_fraction": float(reached.mean()),
        "study": counts,
        "components": list(system.initial_names),
        "starts": system.to_display(benchmark.initial_states(system)).tolist(),
        "reached": reached.tolist(),
        "twin_angle_deg": np.round(np.rad2deg(angle), 4).tolist(),
        "provenance": {
            "command": command_line(argv, "nsa.reachability"),
            "date": datetime.now(UTC).isoformat(timespec="seconds"),
            "git_commit": provenance.git_commit(),
            "versions": provenance.versions(),
        },
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m nsa.reachability", description=__doc__)
    p.add_argument("system")
    p.add_argument("benchmark", help="the benchmark's name; its file names the ceiling file")
    for axis in AXES:
        p.add_argument(f"--{axis}", type=int, default=getattr(Budget(), axis))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--study",
        action="store_true",
        help="the convergence study: fewer restarts, then iterations and knots doubled",
    )
    p.add_argument("--quiet", action="store_true")
    argv = sys.argv[1:] if argv is None else argv
    args = p.parse_args(argv)
    try:
        cls = get_system(args.system)
        path = benchmark_path(cls, args.benchmark)
        benchmark = load_benchmark(path)
        if benchmark.ceiling is None:
            raise BenchmarkError(f"{path.name} names no ceiling file (ceiling = ...)")
        system = benchmark.make_system(cls)
        benchmark.check(system)
        if getattr(system, "attitude", None) is None or len(system.attitude.dofs) != 2:
            raise BenchmarkError(
                f"{system.name}: the planner plans for a free-floating robot steered by two "
                "joints (nsa.systems.momentum_twin), as the tailed robot is"
            )
        budget = Budget(**{a: getattr(args, a) for a in AXES})
        if min(asdict(budget).values()) < 1:
            raise BenchmarkError(f"every budget axis must be at least 1, got {budget}")
        data = ceiling_file(system, benchmark, budget, args.seed, args.study, not args.quiet, argv)
    except BenchmarkError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out = path.parent / benchmark.ceiling
    write_atomic(out, json.dumps(data, indent=1) + "\n")
    for row in data["study"]:
        b = row["budget"]
        print(
            f"  knots {b['knots']}, iterations {b['iterations']}, restarts {b['restarts']}: "
            f"{row['converged']}/{data['n']} (all runs so far: {row['union']})"
        )
    print(f"{benchmark.name}: the ceiling is {data['converged']}/{data['n']} starts; written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
