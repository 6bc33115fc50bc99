"""Why flight runs end unconverged: re-runs results/tailed_robot/flight's grid and, at the
horizon, splits the unconverged runs into those with a tail joint within 2 deg of a stop
(the commands slow the tail to rest there and the limiter freezes the whole command) and
those with lambda = K e within 8 deg of the null line of J+ (|cos| > 0.99: IKC's trap).
Of those at a stop it counts the ones with lambda nearly in range(J) (|cos| < 0.1): no null
space trap, but a descent that needs more tail travel than the range has left.

    python scripts/tailed_robot_traps.py > results/tailed_robot/flight/traps.txt
"""

import numpy as np

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.core.linalg import null_direction
from nsa.run.rollout import rollout
from nsa.systems import get_system

robot = get_system("tailed_robot")()
benchmark = load_benchmark(benchmark_path(robot, "flight"))
x0 = benchmark.initial_states(robot)
steps = round(benchmark.horizon / robot.dt)
for label, controller in benchmark.build_controllers().items():
    end = {}

    def at_end(k, batch, diverged, controller=controller, end=end):
        if k == steps:
            o = robot.observe(batch)
            lam = np.asarray(controller.K) * robot.error(np.zeros(3), o.x)
            t = null_direction.batch(o.J)
            end["cos"] = np.abs(np.einsum("bi,bi->b", t, lam)) / np.linalg.norm(lam, axis=1)
            q = batch.qpos[:, robot.stops.qpos]
            lo, hi = robot.stops.range.T
            end["margin"] = np.rad2deg(np.minimum(q - lo, hi - q)).min(axis=1)

    r = rollout(
        robot,
        controller,
        x0,
        benchmark.target_state(robot),
        benchmark.horizon,
        benchmark.tolerances(robot),
        nthread=1,
        progress=False,
        observer=at_end,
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
