"""Where a closed loop's time goes: physics, the control law, and the bookkeeping between.

    python speed/loop_parts.py [--tree DIR ...] [--repeats 3] [--json FILE] -- NSA.BENCH ARGS

    e.g. python speed/loop_parts.py --tree /tmp/before --tree /tmp/after -- unicycle \\
             --grid --horizon 6

For each controller of the job (nsa.bench's arguments after --, as speed/replay.py reads
them), one `rollout()` on one thread as the job's chunk runs it, with two clocks inside:

  physics     the seconds inside `Batch.step` (MuJoCo, the GIL released)
  law         the seconds inside the controller's `command` (the compiled law and its
              numpy call, what a plug-in controller would replace)
  bookkeeping the rest of the closed loop: observing, the error and measures, limits,
              saturation, effort and failure checks, the records

and `replay` (speed/replay.py) of the same closed loop beside it. The loop's own physics can
cost more than replay's: the Python between the steps evicts MuJoCo's data from the caches.
Each --tree (default: the one this script is in) runs in its own process of this script;
the trees take turns, round by round, after an untimed warm-up round. Prints medians and
min-max of every part and of the ratios to replay, per tree.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from timing import spread

HERE = Path(__file__).resolve().parents[1]
PARTS = ("rollout", "physics", "law", "bookkeeping", "replay")


def serve(argv: list[str]) -> None:
    """In a tree's process: answer each line of stdin with one JSON line, the seconds of
    every part of every controller's closed loop."""
    import mujoco.batch
    import replay

    system, benchmark, args = replay.job(argv)
    tapes = {
        label: replay.record(system, benchmark, args, label) for label in benchmark.controllers
    }
    clock = {"physics": 0.0, "law": 0.0}
    step = mujoco.batch.Batch.step

    def timed_step(self, *a, **k):
        start = time.perf_counter()
        try:
            return step(self, *a, **k)
        finally:
            clock["physics"] += time.perf_counter() - start

    mujoco.batch.Batch.step = timed_step
    # The controllers' classes' `command` timed (each closed loop builds its controller
    # afresh, of these classes); a command that calls another's, as NSA-QP calls NSA's,
    # counts once.
    depth = [0]
    for cls in {type(c) for c in benchmark.build_controllers().values()}:

        def timed_command(self, *a, _command=cls.command, **k):
            depth[0] += 1
            start = time.perf_counter()
            try:
                return _command(self, *a, **k)
            finally:
                depth[0] -= 1
                if not depth[0]:
                    clock["law"] += time.perf_counter() - start

        cls.command = timed_command
    print(json.dumps({"controllers": list(tapes)}), flush=True)
    for line in sys.stdin:
        if not line.strip():
            return
        answer = {}
        for label, tape in tapes.items():
            clock.update(physics=0.0, law=0.0)
            total = replay.closed_loop(system, benchmark, args, label, 1)
            parts = {"rollout": total, **clock}
            parts["bookkeeping"] = total - clock["physics"] - clock["law"]
            clock["physics"] = 0.0
            parts["replay"] = replay.replay(system, benchmark, tape, 1)[0]
            answer[label] = parts
        print(json.dumps(answer), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", type=Path, help="a source tree (repeatable)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path, help="write every number here")
    ap.add_argument("bench_args", nargs=argparse.REMAINDER, help="-- then nsa.bench's arguments")
    args = ap.parse_args()
    argv = args.bench_args[1:] if args.bench_args[:1] == ["--"] else args.bench_args
    if not argv:
        ap.error("give nsa.bench's arguments after --, e.g. -- unicycle --grid --horizon 6")
    trees = args.tree or [HERE]
    procs = {}
    for tree in trees:
        env = dict(os.environ, PYTHONPATH=f"{tree}{os.pathsep}{HERE / 'speed'}")
        cmd = [sys.executable, __file__, "--serve", json.dumps(argv)]
        procs[tree] = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, text=True
        )
        if not procs[tree].stdout.readline():
            raise SystemExit(f"{tree}: the timing process ended (exit {procs[tree].wait()})")
    rounds = {tree: {} for tree in trees}
    for round_ in range(args.repeats + 1):  # round 0: the untimed warm-up
        for tree, proc in procs.items():
            proc.stdin.write("1\n")
            proc.stdin.flush()
            answer = json.loads(proc.stdout.readline())
            for label, parts in answer.items():
                for part, seconds in parts.items():
                    rounds[tree].setdefault(label, {}).setdefault(part, [])
                    if round_:
                        rounds[tree][label][part].append(seconds)
        print(f"  round {round_ or 'warm-up'} done", file=sys.stderr, flush=True)
    for proc in procs.values():
        proc.stdin.close()
        proc.wait()
    report = {"command": argv, "repeats": args.repeats, "trees": {}}
    for tree in trees:
        print(f"{tree} ({' '.join(argv)}, 1 thread), seconds, median [min - max]:")
        rows = {}
        for label, parts in rounds[tree].items():
            v = {k: np.asarray(x) for k, x in parts.items()}
            rows[label] = {
                "seconds": {k: spread(x) for k, x in v.items()},
                "over_replay": {k: spread(x / v["replay"]) for k, x in v.items()},
            }
            for part in PARTS:
                s, r = rows[label]["seconds"][part], rows[label]["over_replay"][part]
                print(
                    f"  {label:>8} {part:<12} {s['median']:7.3f} [{s['min']:.3f} - {s['max']:.3f}]"
                    f"   / replay {r['median']:.3f} [{r['min']:.3f} - {r['max']:.3f}]"
                )
        report["trees"][str(tree)] = rows
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--serve"]:
        serve(json.loads(sys.argv[2]))
    else:
        main()
