"""The planners' time per plan for one robot on one core, against the time between plans.

    python speed/plan_time.py [--systems unicycle,underwater_vehicle] [--starts 5]
                              [--repeats 20] [--json FILE]

A robot plans on board, for itself alone: a plan must fit the time between plans (the
control period, or the planner's `replan`). For every system with a benchmark that runs
both planners (labels `nsa_mpc` and `mpc`, beside its NSA law), at its first --starts starts,
one Batch of one simulation is placed at each start as the runner places it, and a plan is
timed there for `nsa_mpc` and `mpc` as the benchmark sets them, beside NSA's own command,
the baseline. A plan is timed as the closed loop makes it after its first: the command
that plans again, its last plan kept (that plan, moved on, competes with the nominal).
Each is called once untimed (compiling or loading, first-touch, and the plan to keep), then
--repeats times round-robin over the three, on one thread (numba's and BLAS's pinned
before import).
Prints per system the median and min-max of milliseconds per command, the share of the
period each planner takes, and its ratio to NSA's command; --json writes every number.
"""

from __future__ import annotations

import os

for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = "1"  # one core, as on board

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import spread  # noqa: E402

from nsa.benchmark import benchmark_files, load_benchmark  # noqa: E402
from nsa.control import InputLimits  # noqa: E402
from nsa.core.gl import import_mujoco  # noqa: E402
from nsa.systems import get_system, system_names  # noqa: E402

mujoco = import_mujoco()


def placed(system, benchmark, x0):
    """One Batch of one simulation at the start x0, its observation, limits and target."""
    batch = mujoco.batch.Batch(system.model, 1, nthread=1)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0[None])
    batch.forward()
    obs = system.observe(batch)
    target = benchmark.target_state(system)
    G, c = system.actuator_map(batch)
    ranges = system.control_range(batch)
    limits = InputLimits(G, c, ranges[..., 0], ranges[..., 1], system.range_barrier(batch))
    return batch, obs, limits, target


def planner_benchmark(cls):
    """The system's benchmark that runs both planners (`nsa_mpc` and `mpc` labels), the
    first by name; None if it has none."""
    for path in benchmark_files(cls).values():
        benchmark = load_benchmark(path)
        if {"nsa_mpc", "mpc"} <= set(benchmark.controllers):
            return benchmark
    return None


def time_system(name: str, starts: int, repeats: int) -> dict | None:
    """The planners of the system's planner benchmark, as it runs them, timed against the
    time between their plans (its control period, or the planner's `replan`)."""
    cls = get_system(name)
    benchmark = planner_benchmark(cls)
    if benchmark is None:
        return None
    system = benchmark.make_system(cls)
    laws = benchmark.build_controllers()
    nsa = next(c for c in laws.values() if c.name == "nsa")  # the benchmark's NSA (or PSC)
    controllers = {"nsa": nsa, "nsa_mpc": laws["nsa_mpc"], "mpc": laws["mpc"]}
    period = benchmark.sensing.control_period or system.dt
    between = {k: max(period, controllers[k].replan) for k in ("nsa_mpc", "mpc")}
    times = {label: [] for label in controllers}
    for x0 in benchmark.initial_states(system)[:starts]:
        batch, obs, limits, target = placed(system, benchmark, x0)
        e = system.error(target, obs.x)
        models = {
            label: system.prediction(batch, target, period)
            for label, c in controllers.items()
            if c.predicts
        }

        kept = {}  # per planner, its first plan, due again: (plan, age, time since it)

        def call(label):
            extra = ()
            c = controllers[label]
            if label in models:
                model = models[label]
                model.memory.clear()
                if label in kept:  # a plan each time, not a plan followed
                    model.memory[c.name] = kept[label]
                extra = (model,)
            start = time.perf_counter()
            c.command(e, obs.J, obs.f, limits, *extra)
            return time.perf_counter() - start

        for label in controllers:  # warm: compiled or loaded, memory touched
            call(label)
            if label in models:
                plan, age, _ = models[label].memory[controllers[label].name]
                kept[label] = (plan, age, max(controllers[label].replan - period, 0.0))
        for _ in range(repeats):
            for label in controllers:
                times[label].append(call(label))
    ms = {label: spread(np.array(t) * 1e3) for label, t in times.items()}
    return {
        "benchmark": benchmark.name,
        "ms_between_plans": {k: v * 1e3 for k, v in between.items()},
        "ms_per_command": ms,
        "share_of_period": {k: ms[k]["median"] / (between[k] * 1e3) for k in between},
        "ratio_to_nsa": {k: ms[k]["median"] / ms["nsa"]["median"] for k in between},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", default=",".join(system_names()))
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    out = {"systems": {}}
    for name in args.systems.split(","):
        result = time_system(name, args.starts, args.repeats)
        if result is None:
            print(f"{name}: no benchmark with the planners (nsa_mpc and mpc labels)")
            continue
        out["systems"][name] = result
        ms = result["ms_per_command"]
        cells = ", ".join(
            f"{k} {v['median']:.2f} ms ({v['min']:.2f}-{v['max']:.2f})" for k, v in ms.items()
        )
        share = ", ".join(
            f"{k} {v:.0%} of {result['ms_between_plans'][k]:.0f} ms"
            for k, v in result["share_of_period"].items()
        )
        print(f"{name} ({result['benchmark']}): {cells}; of the time between plans: {share}")
    print(json.dumps(out))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
