"""Why flight runs end unconverged: re-runs results/tailed_robot/flight's grid and, at the
horizon, splits the unconverged runs into those with a tail joint within 2 deg of a stop
(the commands slow the tail to rest there and the limiter freezes the whole command) and
those with lambda = K e within 8 deg of the null line of J+ (|cos| > 0.99: IKC's trap).
Of those at a stop it counts the ones with lambda nearly in range(J) (|cos| < 0.1): no null
space trap, but a descent that needs more tail travel than the range has left.

    python scripts/tailed_robot_traps.py > results/tailed_robot/flight/traps.txt

With `--benchmark flight_mpc --controllers mpc nsa_mpc` it does the same for the planners,
and counts too, where the benchmark has a ceiling, the unconverged runs that the ceiling's
search reached (the starts a planner misses though a path exists):

    python scripts/tailed_robot_traps.py --benchmark flight_mpc \
        --controllers mpc nsa_mpc nsa_mpc_ikc_start nsa_mpc_no_null_weight \
        > results/tailed_robot/flight_mpc/traps.txt

`--trace 1 94 132` runs those starts alone and prints, every 50 ms, each one's error, tail
angles, |cos(lambda, t)|, the descent's direction J+ lambda and the tail servos'
admissible rates (the stop rule's).
"""

import argparse
import json

import numpy as np

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.core.linalg import null_direction
from nsa.run.rollout import rollout
from nsa.systems import get_system

p = argparse.ArgumentParser()
p.add_argument("--benchmark", default="flight")
p.add_argument("--controllers", nargs="+", help="the benchmark's labels (default: all)")
p.add_argument("--trace", type=int, nargs="+", help="starts (indices) to trace")
args = p.parse_args()
cls = get_system("tailed_robot")
path = benchmark_path(cls, args.benchmark)
benchmark = load_benchmark(path)
robot = benchmark.make_system(cls)
x0 = benchmark.initial_states(robot)
steps = round(benchmark.horizon / robot.dt)
reached = None
if benchmark.ceiling is not None:
    reached = np.array(json.loads((path.parent / benchmark.ceiling).read_text())["reached"])
if args.trace:
    x0 = x0[args.trace]
    reached = None if reached is None else reached[args.trace]
built = benchmark.build_controllers()
for label in args.controllers or list(built):
    controller = built[label]
    end = {}

    def observe(k, batch, diverged, controller=controller, end=end, label=label):
        tracing = args.trace and k % 50 == 0
        if not (tracing or k == steps):
            return
        o = robot.observe(batch)
        e = robot.error(np.zeros(3), o.x)
        lam = np.asarray(controller.K) * e
        t = null_direction.batch(o.J)
        cos = np.abs(np.einsum("bi,bi->b", t, lam)) / np.linalg.norm(lam, axis=1)
        q = batch.qpos[:, robot.stops.qpos]
        if tracing:
            rates = robot.control_range(batch)
            descent = np.einsum("bij,bj->bi", np.linalg.pinv(o.J), lam)  # J+ lambda
            for i, start in enumerate(args.trace):
                print(
                    f"  {label} start {start}, {k * robot.dt:.2f} s: error "
                    f"{np.rad2deg(np.linalg.norm(lam[i])):.2f} deg, tail "
                    f"{np.round(np.rad2deg(q[i]), 1).tolist()} deg, "
                    f"|cos(lambda, t)| {cos[i]:.3f}, descent J+ "
                    f"lambda {np.round(descent[i], 4).tolist()}, admissible rates "
                    f"{np.round(rates[i], 3).tolist()} rad/s"
                )
        if k == steps:
            end["cos"] = cos
            lo, hi = robot.stops.range.T
            end["margin"] = np.rad2deg(np.minimum(q - lo, hi - q)).min(axis=1)
            end["angle"] = np.linalg.norm(e, axis=1)

    r = rollout(
        robot,
        controller,
        x0,
        benchmark.target_state(robot),
        benchmark.horizon,
        benchmark.tolerances(robot),
        sensing=benchmark.sensing,
        nthread=1,
        progress=False,
        observer=observe,
        model_values=benchmark.model_values(robot),
    )
    bad = ~r.records["converged"]
    stop = bad & (end["margin"] < 2.0)
    null = bad & ~stop & (end["cos"] > 0.99)
    ranged = stop & (end["cos"] < 0.1)
    print(
        f"{label}: unconverged {bad.sum()}/{len(bad)}; tail within 2 deg of a stop: "
        f"{stop.sum()} (of them lambda within 6 deg of range(J): {ranged.sum()}); else "
        f"lambda within 8 deg of the null line of J+: {null.sum()}; "
        f"other: {(bad & ~stop & ~null).sum()}"
    )
    if reached is not None:
        missed = bad & reached
        print(
            f"  of them reached by the ceiling's search: {missed.sum()}; tail within 2 deg "
            f"of a stop: {(missed & stop).sum()} (lambda within 6 deg of range(J): "
            f"{(missed & ranged).sum()}); null line: {(missed & null).sum()}; final error "
            f"p50 {np.rad2deg(np.median(end['angle'][missed])):.1f} deg"
        )
