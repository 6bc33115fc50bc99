"""Throughput of a chunked sweep on each back end: warm, repeated and interleaved.

    python speed/bench_scale.py [--system unicycle] [--points 256] [--horizon 1]
                                [--chunks 4] [--repeats 3] [--memory-points 100000]

Every variant runs the same sweep (--points random starts of the system's default
benchmark, one controller, --horizon seconds) through nsa.run.scale.run, chunk files and all:
  threads_1, threads_2  here, one chunk, a Batch on 1 and on 2 threads
  workers_1, workers_2  a local process pool (spawn) of 1 and 2 workers, --chunks chunks,
                        1 simulation thread each
  dask_2                a Dask LocalCluster of 2 worker processes, 1 thread each
Each back end stays warm (pool and cluster started once, every worker having run a chunk)
through a warm-up round, then --repeats rounds round-robin (A B C ... A B C ...), so that
a busy spell of a shared CPU falls on every variant alike. Prints per variant the median
and min-max of simulated point-steps per second, the parallel efficiency of each 2-way
variant (its median throughput over twice its 1-way counterpart's; dask over workers_1),
a JSON line of every number, and with --memory-points the peak resident memory of a
chunked `nsa.bench` sweep of that many points in a fresh process.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.run import scale
from nsa.run.backends import Backend
from nsa.systems import get_system


def spread(values) -> dict:
    v = np.asarray(values, dtype=float)
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}


def variants(points: int, chunks: int) -> dict:
    """name -> (backend, chunk size, simulation threads)."""
    per = -(-points // chunks)
    return {
        "threads_1": (Backend("local", 0), points, 1),
        "threads_2": (Backend("local", 0), points, 2),
        "workers_1": (Backend("local", 1), per, 1),
        "workers_2": (Backend("local", 2), per, 1),
        "dask_2": (Backend("dask", 2), per, 1),
    }


def peak_rss_mb(points: int, system: str, horizon: float) -> dict:
    """Peak RSS of a chunked sweep of `points` random starts in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "nsa.bench", system, "--grid", "--samples", str(points)]
        cmd += ["--horizon", str(horizon), "--threads", "1", "--quiet", "--out", tmp]
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"memory sweep failed: {proc.stderr.strip()}")
    kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # Linux: KiB
    return {"points": points, "horizon": horizon, "peak_rss_mb": kib / 1024, "wall_s": wall}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--system", default="unicycle")
    p.add_argument("--controller", default="nsa")
    p.add_argument("--points", type=int, default=256)
    p.add_argument("--horizon", type=float, default=1.0)
    p.add_argument("--chunks", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--memory-points", type=int, default=0)
    p.add_argument("--memory-horizon", type=float, default=0.1)
    args = p.parse_args()

    cls = get_system(args.system)
    benchmark = load_benchmark(benchmark_path(cls)).with_overrides(
        controllers=[args.controller], samples=args.points, horizon=args.horizon
    )
    system = benchmark.make_system(cls, None)
    steps = max(1, round(benchmark.horizon / system.dt))
    work = args.points * steps  # simulated point-steps per sweep
    todo = variants(args.points, args.chunks)
    times: dict[str, list[float]] = {name: [] for name in todo}
    with tempfile.TemporaryDirectory() as tmp:
        for round_ in range(args.repeats + 1):  # round 0: the warm-up
            for name, (backend, chunk, threads) in todo.items():
                start = time.perf_counter()
                out = scale.run(
                    system,
                    benchmark,
                    Path(tmp) / name,
                    backend,
                    chunk_size=chunk,
                    threads=threads,
                    progress=False,
                )
                wall = time.perf_counter() - start
                assert not out.failed, out.failed
                if round_:
                    times[name].append(wall)
        for backend, _, _ in todo.values():
            backend.close()
    rate = {name: spread([work / t for t in ts]) for name, ts in times.items()}
    med = {name: r["median"] for name, r in rate.items()}
    efficiency = {
        "threads_2": med["threads_2"] / (2 * med["threads_1"]),
        "workers_2": med["workers_2"] / (2 * med["workers_1"]),
        "dask_2": med["dask_2"] / (2 * med["workers_1"]),
    }
    print(
        f"{args.system}/{args.controller}: {args.points} points x {steps} steps, "
        f"{args.chunks} chunks for the pools, {args.repeats} rounds after a warm-up"
    )
    for name, r in rate.items():
        print(
            f"  {name:10s} {r['median'] / 1e6:7.3f} M steps/s  "
            f"(min {r['min'] / 1e6:.3f}, max {r['max'] / 1e6:.3f})"
        )
    for name, e in efficiency.items():
        print(f"  parallel efficiency {name}: {e:.2f}")
    result = {
        "system": args.system,
        "controller": args.controller,
        "points": args.points,
        "steps": steps,
        "chunks": args.chunks,
        "repeats": args.repeats,
        "steps_per_s": rate,
        "efficiency": efficiency,
    }
    if args.memory_points:
        result["memory"] = peak_rss_mb(args.memory_points, args.system, args.memory_horizon)
        m = result["memory"]
        print(
            f"  chunked sweep of {m['points']} points ({m['horizon']} s): peak RSS "
            f"{m['peak_rss_mb']:.0f} MB, {m['wall_s']:.1f} s"
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
