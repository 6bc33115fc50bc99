"""The main job against its physics floor: the whole `python -m nsa.bench SYSTEM --grid`
process, its closed loops, and their replay.

    python speed/bench_job.py [--system unicycle ... | --system all] [--horizon H]
                              [--points N] [--threads 1 [2]] [--repeats 3]
                              [--tree DIR ...] [--json FILE] [-- EXTRA BENCH OPTIONS]

Per system (its default benchmark, or what the EXTRA options of nsa.bench ask), per source
tree, on each --threads T:
  whole     the process `python -m nsa.bench SYSTEM --grid [--horizon H] --threads T`,
            what a user runs: wall and CPU time (user and system, its threads summed: less
            moved by other load on a shared machine than the wall time)
  rollout   `nsa.run.rollout.rollout()` in-process of every controller of the benchmark, as
            the job runs it (the same starts, target, sensing, limiting, model values,
            threads, lanes); summed over the controllers
  replay    each closed loop's Batch set up again (one Batch on T threads, where the
            job may run lanes) stepping the closed loop's own recorded commands on the
            simulations it stepped, nothing else in Python (speed/replay.py): the physics
            floor; summed over the controllers. The system's before_step runs too (the
            underwater vehicles' hydrodynamics, in Python, is physics the job runs)
  imports   `python -c "import nsa.bench"`: the process's start and imports (MuJoCo,
            matplotlib and nsa itself; nsa.bench imports them all)
and the ratios whole / replay, rollout / replay and, with several --threads, the whole
process on the first T over each other; and where the whole process's time goes: imports,
closed loops (rollout) and the rest (results, report, figures) = whole - imports - rollout.
--points N runs N random starts in the grid's box (nsa.bench --samples N --seed 0). A
job must run its starts in one chunk (at most --chunk-size, 4,096 by default).

Each --tree is a source tree of this package (a checkout or `git worktree` of some commit;
default: the one this script is in), imported through PYTHONPATH by the same interpreter;
its rollouts and replays run in one process of speed/replay.py per tree, which records the
commands once (untimed) and stays warm. Everything runs once untimed (a warm-up: the
compiled kernels' caches fill, the files are in the page cache), then --repeats rounds in
turn (tree A, tree B, ...; whole, rollout, replay), so that a busy spell of a shared CPU
falls on every variant alike. Prints the median and min-max of every time, and of every
ratio its per-round ratios' (so that what was measured side by side is compared), and of
each tree's times the per-round ratio to the first tree's in the JSON.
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
REPLAY = Path(__file__).resolve().with_name("replay.py")
SYSTEMS = ("unicycle", "tailed_robot", "underwater_vehicle", "underwater_heave", "floating_arm")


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


def run_imports(tree: Path) -> float:
    """Wall seconds of a process that starts and imports nsa.bench, and nothing else."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import nsa.bench"], check=True, env=env, cwd="/")
    return time.perf_counter() - start


class Replay:
    """speed/replay.py on one source tree: the job's closed loops recorded, then timed."""

    def __init__(self, tree: Path, argv: list[str]):
        env = dict(os.environ, PYTHONPATH=str(tree))
        cmd = [sys.executable, str(REPLAY), json.dumps(argv)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        self.tree, self.setup = tree, self.read()
        self.lanes, self.mismatch = {}, 0.0  # rollout's lanes by threads; replay's largest

    def read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"{self.tree}: {REPLAY.name} ended (exit {self.proc.wait()})")
        return json.loads(line)

    def times(self, threads: int) -> dict[str, float]:
        """The seconds of rollout and replay on `threads` threads: of every controller
        (`rollout_LABEL_T`) and their sum (`rollout_T`)."""
        self.proc.stdin.write(f"{threads}\n".encode())
        self.proc.stdin.flush()
        answer = self.read()
        self.lanes[threads] = answer["lanes"]
        self.mismatch = max(self.mismatch, answer["mismatch"])
        out = {}
        for kind in ("rollout", "replay"):
            seconds = answer[f"{kind}_s"]
            out[f"{kind}_{threads}"] = sum(seconds.values())
            out |= {f"{kind}_{label}_{threads}": s for label, s in seconds.items()}
        return out

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait()


def commit(tree: Path) -> str | None:
    """The git commit a source tree is at (with -dirty for changes), or None."""
    proc = subprocess.run(
        ["git", "describe", "--always", "--dirty", "--abbrev=12"],
        capture_output=True,
        text=True,
        cwd=tree,
    )
    return proc.stdout.strip() or None


def bench_argv(system: str, args: argparse.Namespace, extra: list[str]) -> list[str]:
    """nsa.bench's arguments for the system, less --threads."""
    argv = [system, "--grid"]
    if args.horizon is not None:
        argv += ["--horizon", repr(args.horizon)]
    if args.points is not None:
        argv += ["--samples", str(args.points), "--seed", "0"]
    return argv + extra


def one_round(replays: dict[Path, Replay], argv: list[str], threads: list[int]) -> dict:
    """Per tree, the seconds of imports, and on each T of the whole process (wall, CPU),
    rollout and replay; the trees in turn."""
    got = {tree: {"imports": run_imports(tree)} for tree in replays}
    for T in threads:
        for tree, replay in replays.items():
            got[tree][f"job_wall_{T}"], got[tree][f"job_cpu_{T}"] = run_job(
                tree, [*argv, "--threads", str(T)]
            )
            got[tree] |= replay.times(T)
    return got


def measure(trees: list[Path], argv: list[str], threads: list[int], repeats: int) -> dict:
    """Per tree, the setup of its replay process and every timed round's seconds, after
    a warm-up round."""
    replays = {tree: Replay(tree, argv) for tree in trees}
    rounds = {tree: {} for tree in trees}
    try:
        for round_ in range(repeats + 1):  # round 0 is the untimed warm-up
            got = one_round(replays, argv, threads)
            print(f"  round {round_ or 'warm-up'} done", flush=True)
            for tree, values in got.items():
                for key, seconds in values.items():
                    rounds[tree].setdefault(key, []).extend([seconds] if round_ else [])
    finally:
        for replay in replays.values():
            replay.close()
    return {
        tree: {"setup": r.setup, "lanes": r.lanes, "mismatch": r.mismatch, "rounds": rounds[tree]}
        for tree, r in replays.items()
    }


def summarize(row: dict, threads: list[int], first: dict) -> None:
    """Add to a tree's row the spread of every time, the ratios, the breakdown of the whole
    process and the ratios of its times to the first tree's."""
    v = {k: np.asarray(x) for k, x in row["rounds"].items()}
    row["times"] = {k: spread(x) for k, x in v.items()}
    row["ratios"] = {}
    row["breakdown"] = {}
    for T in threads:
        row["ratios"][f"job_over_replay_{T}"] = spread(v[f"job_wall_{T}"] / v[f"replay_{T}"])
        row["ratios"][f"rollout_over_replay_{T}"] = spread(v[f"rollout_{T}"] / v[f"replay_{T}"])
        rest = v[f"job_wall_{T}"] - v["imports"] - v[f"rollout_{T}"]
        row["breakdown"][T] = {
            "imports": spread(v["imports"]),
            "closed_loops": spread(v[f"rollout_{T}"]),
            "rest": spread(rest),
        }
    for T in threads[1:]:
        row["ratios"][f"job_{threads[0]}_over_{T}"] = spread(
            v[f"job_wall_{threads[0]}"] / v[f"job_wall_{T}"]
        )
    row["ratios_to_first"] = {k: spread(x / np.asarray(first[k])) for k, x in v.items()}


def show(label: str, stats: list[dict]) -> None:
    """One row: the label, then each column's median [min - max]."""
    cells = [f"{s['median']:8.3f} [{s['min']:.3f} - {s['max']:.3f}]" for s in stats]
    print((f"    {label:34s} " + "  ".join(f"{c:28s}" for c in cells)).rstrip())


def report(system: str, rows: dict, threads: list[int]) -> None:
    """Print each tree's times, ratios and breakdown, one column per thread count."""
    for tree, row in rows.items():
        s = row["setup"]
        print(
            f"{system}/{s['benchmark']} on {tree}: {s['points']} starts, {s['steps']} steps, "
            f"controllers {', '.join(s['controllers'])} (replayed steps: "
            f"{', '.join(str(k) for k in s['replayed_steps'].values())}); lanes "
            + ", ".join(f"{row['lanes'][T]} on {T} thr" for T in threads)
        )
        t, r = row["times"], row["ratios"]
        heads = "  ".join(f"{f'{T} thread(s)':28s}" for T in threads)
        print(f"    {'seconds, median [min - max]':34s} {heads}".rstrip())
        show("whole process, wall", [t[f"job_wall_{T}"] for T in threads])
        show("whole process, CPU", [t[f"job_cpu_{T}"] for T in threads])
        show("rollout(), every controller", [t[f"rollout_{T}"] for T in threads])
        show("replay, every controller", [t[f"replay_{T}"] for T in threads])
        for label in s["controllers"]:
            show(f"  {label}: rollout", [t[f"rollout_{label}_{T}"] for T in threads])
            show(f"  {label}: replay", [t[f"replay_{label}_{T}"] for T in threads])
        show("whole / replay", [r[f"job_over_replay_{T}"] for T in threads])
        show("rollout / replay", [r[f"rollout_over_replay_{T}"] for T in threads])
        for T in threads[1:]:
            show(f"whole, {threads[0]} thr / {T} thr", [r[f"job_{threads[0]}_over_{T}"]])
        for T in threads:
            b, whole = row["breakdown"][T], t[f"job_wall_{T}"]["median"]
            parts = ", ".join(
                f"{name} {b[key]['median']:.2f} s ({b[key]['median'] / whole:.0%})"
                for key, name in (
                    ("imports", "imports"),
                    ("closed_loops", "closed loops"),
                    ("rest", "rest (results, report, figures)"),
                )
            )
            print(f"    whole on {T} thr, {whole:.2f} s: {parts}")
        print(
            f"    replay's end states differ from the closed loop's by at most "
            f"{row['mismatch']:.1e}"
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--system", action="append", help=f"repeatable, or all: {', '.join(SYSTEMS)}")
    p.add_argument("--horizon", type=float, help="simulated seconds (default: the benchmark's)")
    p.add_argument("--points", type=int, help="random starts in the grid's box (seed 0)")
    p.add_argument("--threads", type=int, nargs="+", default=[1], help="simulation threads")
    p.add_argument("--tree", action="append", type=Path, help="a source tree (repeatable)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", type=Path, help="write every number here")
    args, extra = p.parse_known_args()
    extra = [a for a in extra if a != "--"]
    systems = args.system or ["unicycle"]
    systems = list(SYSTEMS) if "all" in systems else systems
    trees = [t.resolve() for t in (args.tree or [HERE])]
    out = {"repeats": args.repeats, "threads": args.threads, "systems": {}}
    out["commits"] = {str(t): commit(t) for t in trees}
    for system in systems:
        argv = bench_argv(system, args, extra)
        print(
            f"python -m nsa.bench {' '.join(argv)} --threads T, {args.repeats} round(s)", flush=True
        )
        rows = measure(trees, argv, args.threads, args.repeats)
        first = rows[trees[0]]["rounds"]
        for row in rows.values():
            summarize(row, args.threads, first)
        report(system, rows, args.threads)
        out["systems"][system] = {"command": argv, "trees": {str(t): r for t, r in rows.items()}}
        if args.json:  # after every system: a long run keeps what it measured
            args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
