"""The main job end to end: the whole `python -m nsa.bench SYSTEM --grid` process, timed.

    python speed/bench_job.py [--system unicycle] [--tree DIR ...] [--repeats 3]
                              [--threads N] [--json FILE] [-- EXTRA BENCH OPTIONS]

What a user runs is the whole process: its imports, every controller of the benchmark, the
results, the report and the figures. Each --tree is a source tree of this package (a
checkout or `git worktree` of some commit; default: the one this script is in), imported
through PYTHONPATH by the same interpreter, so that two versions of the code run on the
same machine, starts, steps and threads. Each tree runs once untimed (a warm-up: the
compiled kernels' caches fill, the files are in the page cache), then --repeats rounds
round-robin (A B A B ...), so that a busy spell of a shared CPU falls on every tree alike.
Prints per tree the median and min-max of the wall time and of the process's CPU time (user
and system, its threads summed: less moved by other load on a shared machine than the wall
time), and the median of each one's per-round ratio to the first tree's.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import spread

HERE = Path(__file__).resolve().parents[1]


def cpu_seconds() -> float:
    """User and system CPU time of this process's finished children so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_job(tree: Path, argv: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one `python -m nsa.bench` process on the source tree."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "nsa.bench", *argv, "--quiet", "--out", tmp]
        cpu, start = cpu_seconds(), time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp)
        wall, cpu = time.perf_counter() - start, cpu_seconds() - cpu
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: {' '.join(cmd)} failed: {proc.stderr.strip()[-500:]}")
    return wall, cpu


def commit(tree: Path) -> str | None:
    """The git commit a source tree is at (with -dirty for changes), or None."""
    proc = subprocess.run(
        ["git", "describe", "--always", "--dirty", "--abbrev=12"],
        capture_output=True,
        text=True,
        cwd=tree,
    )
    return proc.stdout.strip() or None


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--system", default="unicycle")
    p.add_argument("--tree", action="append", type=Path, help="a source tree (repeatable)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=0, help="simulation threads (0: all)")
    p.add_argument("--json", type=Path, help="write every number here")
    args, extra = p.parse_known_args()
    extra = [a for a in extra if a != "--"]
    trees = [t.resolve() for t in (args.tree or [HERE])]
    argv = [args.system, "--grid", "--threads", str(args.threads), *extra]
    print(f"python -m nsa.bench {' '.join(argv)}, {len(trees)} trees, {args.repeats} rounds")
    for tree in trees:
        run_job(tree, argv)  # warm-up, untimed
    times = {str(t): {"wall_s": [], "cpu_s": []} for t in trees}
    for r in range(args.repeats):
        for tree in trees:
            wall, cpu = run_job(tree, argv)
            times[str(tree)]["wall_s"].append(wall)
            times[str(tree)]["cpu_s"].append(cpu)
        print(
            f"round {r + 1}: "
            + ", ".join(
                f"{w['wall_s'][-1]:.1f} s ({w['cpu_s'][-1]:.1f} s CPU)" for w in times.values()
            )
        )
    first = times[str(trees[0])]
    rows = {}
    for tree, w in times.items():
        rows[tree] = {"rounds": w}
        for key in ("wall_s", "cpu_s"):
            rows[tree][key] = spread(w[key])
            rows[tree][f"{key}_ratio_to_first"] = spread(np.asarray(w[key]) / first[key])
        print(
            f"{tree}: wall {rows[tree]['wall_s']['median']:.2f} s "
            f"({rows[tree]['wall_s']['min']:.2f}-{rows[tree]['wall_s']['max']:.2f}, "
            f"x{rows[tree]['wall_s_ratio_to_first']['median']:.3f} of the first); "
            f"CPU {rows[tree]['cpu_s']['median']:.2f} s "
            f"({rows[tree]['cpu_s']['min']:.2f}-{rows[tree]['cpu_s']['max']:.2f}, "
            f"x{rows[tree]['cpu_s_ratio_to_first']['median']:.3f})"
        )
    if args.json:
        commits = {str(t): commit(t) for t in trees}
        out = {"command": argv, "repeats": args.repeats, "commits": commits, "trees": rows}
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
