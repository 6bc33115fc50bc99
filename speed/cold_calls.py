"""What a compiled call of the closed loop costs warm, and after a physics step.

    python speed/cold_calls.py [--system underwater_vehicle] [--points 256] [--repeats 300]
                               [--json FILE]

The closed loop calls a dozen compiled functions between two `Batch.step` calls, and each
step runs every simulation's MuJoCo data through the CPU's caches, which may evict the
next calls' code, numpy's and numba's dispatch, and their arrays. This times the runner's
generic per-step calls on `--points` points of a 3-state system (the vehicles' sizes):
the error (`nsa.systems.base.difference`, as System.error runs it), the measures
(`norms`, System.measure), IKC's and NSA's laws (3 x 2) and NSA's skew form on the heave
vehicle's 4 x 3 (one input unpaired), each called alone `--repeats`
times, warm (right after the same call) and cold (right after one `Batch.step` of
`--points` simulations of `--system`, from their model's default state, on one thread),
interleaved call by call. Prints the medians in microseconds and the cold over warm
ratio.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import mujoco.batch
import numpy as np

from nsa.control import IKC, NSA
from nsa.systems import get_system
from nsa.systems.base import difference, norms


def calls(points: int) -> dict:
    """The calls timed, each a function of no arguments, on random states."""
    rng = np.random.default_rng(0)
    x, J = rng.normal(size=(points, 3)), rng.normal(size=(points, 3, 2))
    f = np.zeros((points, 3))
    target, angular = np.zeros(3), np.array([False, False, True])
    components, scale = np.array([[0, 1], [2, -1]]), np.array([1.0, 180.0 / np.pi])
    e = difference.batch(target, x, angular)
    ikc, nsa = IKC(K=(1.0, 1.0, 1.0), kK=0.2), NSA(K=(1.0, 1.0, 1.0), kK=0.2, kN=1.2)
    e4, J4 = rng.normal(size=(points, 4)), rng.normal(size=(points, 4, 3))
    skew = NSA(K=(1.0,) * 4, kK=0.2, kN=1.2, form="skew")
    return {
        "error": lambda: difference.batch(target, x, angular),
        "measures": lambda: norms.batch(e, components, scale),
        "ikc law": lambda: ikc.command(e, J, f),
        "nsa law": lambda: nsa.command(e, J, f),
        "nsa skew": lambda: skew.command(e4, J4, np.zeros((points, 4))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--system", default="underwater_vehicle")
    ap.add_argument("--points", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=300)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    physics = mujoco.batch.Batch(get_system(args.system)().model, args.points, nthread=1)
    timed = calls(args.points)
    seconds = {name: {"warm": [], "cold": []} for name in timed}
    for fn in timed.values():
        fn()  # compiled or loaded, untimed
    for _ in range(args.repeats):
        for name, fn in timed.items():
            for kind in ("warm", "cold"):
                if kind == "cold":
                    physics.step()
                else:
                    fn()  # the call's code and data brought back in
                start = time.perf_counter()
                fn()
                seconds[name][kind].append(time.perf_counter() - start)
    report = {"system": args.system, "points": args.points, "repeats": args.repeats}
    print(f"{args.points} points, cold: after a step of {args.system}'s Batch; median us")
    for name, s in seconds.items():
        warm, cold = (1e6 * float(np.median(s[k])) for k in ("warm", "cold"))
        report[name] = {"warm_us": warm, "cold_us": cold}
        print(f"  {name:10s} warm {warm:7.1f}   cold {cold:7.1f}   cold / warm {cold / warm:5.2f}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
