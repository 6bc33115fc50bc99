"""A hash of every closed loop's outcome, to show that a refactor moved no bit.

    python scripts/fingerprints.py [--horizon 1.0] [--size 2] [--system S] > /tmp/before.txt
    ... change the code ...
    python scripts/fingerprints.py > /tmp/after.txt && diff /tmp/before.txt /tmp/after.txt

For every system and every one of its benchmark files, each controller runs a small grid
(`--size` points per swept axis, or `--size` squared random starts where the grid samples)
for `--horizon` seconds, once as one lane and once as two: one line per run, the SHA-256 of
its records, sample times, trajectory and error, bit for bit. A run that raises prints its
error in place of the hash, so that a changed message shows too. Planners (`predicts`) run
a shorter horizon, a tenth of it, for time.
"""

from __future__ import annotations

import argparse
import hashlib
import sys

import numpy as np

from nsa.benchmark import benchmark_files, load_benchmark
from nsa.run.rollout import Episode, run_episode
from nsa.systems import get_system, system_names


def digest(rollout) -> str:
    h = hashlib.sha256()
    for key in sorted(rollout.records):
        value = np.asarray(rollout.records[key])
        h.update(key.encode())
        h.update(value.astype(str).tobytes() if value.dtype.kind in "OU" else value.tobytes())
    h.update(np.asarray(rollout.times).tobytes())
    h.update(np.ascontiguousarray(rollout.trajectory).tobytes())
    h.update(str(rollout.error).encode())
    return h.hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=1.0)
    ap.add_argument("--size", type=int, default=2)
    ap.add_argument("--system", action="append", help="this system only (repeatable)")
    args = ap.parse_args()
    for name in args.system or system_names():
        cls = get_system(name)
        for bench_name, path in benchmark_files(cls).items():
            bench = load_benchmark(path)
            samples = args.size**2 if bench.grid.samples else None
            bench = bench.with_overrides(size=args.size, samples=samples)
            system = bench.make_system(cls)
            x0 = bench.initial_states(system)
            values = bench.model_values(system)
            for label, controller in bench.build_controllers().items():
                horizon = args.horizon / (10 if getattr(controller, "predicts", False) else 1)
                episode = Episode.from_benchmark(
                    bench.with_overrides(horizon=horizon), system, label, simulations=len(x0)
                )
                for lanes in (1, 2):
                    try:
                        out = digest(
                            run_episode(
                                system,
                                bench.build_controllers()[label],
                                episode,
                                x0,
                                nthread=1,
                                lanes=min(lanes, len(x0)),
                                progress=False,
                                model_values=values,
                            )
                        )
                    except Exception as err:  # noqa: BLE001 - the message is the fingerprint
                        out = f"{type(err).__name__}: {err}"
                    print(f"{name} {bench_name} {label} lanes={lanes} {out}", flush=True)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
