"""The planners' time per command for one robot on one core, against the control period.

    python speed/plan_time.py [--systems unicycle,underwater_vehicle] [--period 0.02]
                              [--starts 5] [--repeats 20] [--json FILE]

A robot plans on board: one plan per control period, for itself alone. For every system
that declares a planning model (System.prediction), at the first --starts starts of its
default benchmark, one Batch of one simulation is placed at each start as the runner
places it, and `command` is timed there for `nsa_mpc` and `mpc` with their default
settings (the gains of the benchmark's `nsa` and `ikc`), beside NSA's own command, the
baseline. Each is called once untimed (compiling or loading, first-touch), then --repeats
times round-robin over the three, on one thread (numba's and BLAS's pinned before import).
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

from nsa.control import MPC, NSAMPC, InputLimits  # noqa: E402
from nsa.gl import import_mujoco  # noqa: E402
from nsa.spec import default_benchmark  # noqa: E402
from nsa.systems import SYSTEMS  # noqa: E402

mujoco = import_mujoco()


def placed(system, bench, x0):
    """One Batch of one simulation at the start x0, its observation, limits and target."""
    batch = mujoco.batch.Batch(system.model, 1, nthread=1)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0[None])
    batch.forward()
    obs = system.observe(batch)
    target = bench.target_state(system)
    G, c = system.actuator_map(batch)
    ranges = system.control_range(batch)
    limits = InputLimits(G, c, ranges[..., 0], ranges[..., 1], system.range_barrier(batch))
    return batch, obs, limits, target


def time_system(name: str, period: float, starts: int, repeats: int) -> dict | None:
    cls = SYSTEMS[name]
    bench = default_benchmark(cls)
    system = bench.make_system(cls)
    if not system.predicts:
        return None
    laws = bench.build_controllers()
    nsa = next(c for c in laws.values() if c.name == "nsa")
    ikc = next(c for c in laws.values() if c.name == "ikc")
    controllers = {
        "nsa": nsa,
        "nsa_mpc": NSAMPC(**nsa.params()),
        "mpc": MPC(K=ikc.K, kK=ikc.kK),
    }
    times = {label: [] for label in controllers}
    for x0 in bench.initial_states(system)[:starts]:
        batch, obs, limits, target = placed(system, bench, x0)
        e = system.error(target, obs.x)
        models = {label: system.prediction(batch, target, period) for label in controllers}

        def call(label):
            c = controllers[label]
            extra = (models[label],) if c.predicts else ()
            start = time.perf_counter()
            c.command(e, obs.J, obs.f, limits, *extra)
            return time.perf_counter() - start

        for label in controllers:  # warm: compiled or loaded, memory touched
            call(label)
        for _ in range(repeats):
            for label in controllers:
                times[label].append(call(label))
    ms = {label: spread(np.array(t) * 1e3) for label, t in times.items()}
    return {
        "ms_per_command": ms,
        "share_of_period": {k: ms[k]["median"] / (period * 1e3) for k in ("nsa_mpc", "mpc")},
        "ratio_to_nsa": {k: ms[k]["median"] / ms["nsa"]["median"] for k in ("nsa_mpc", "mpc")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", default=",".join(sorted(SYSTEMS)))
    parser.add_argument("--period", type=float, default=0.02, help="s between commands")
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    out = {"period_s": args.period, "systems": {}}
    for name in args.systems.split(","):
        result = time_system(name, args.period, args.starts, args.repeats)
        if result is None:
            print(f"{name}: no planning model (System.prediction)")
            continue
        out["systems"][name] = result
        ms = result["ms_per_command"]
        cells = ", ".join(
            f"{k} {v['median']:.2f} ms ({v['min']:.2f}-{v['max']:.2f})" for k, v in ms.items()
        )
        share = ", ".join(f"{k} {v:.0%}" for k, v in result["share_of_period"].items())
        print(f"{name}: {cells}; of the {args.period * 1e3:.0f} ms period: {share}")
    print(json.dumps(out))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
