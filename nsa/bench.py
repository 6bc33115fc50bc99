"""`python -m nsa.bench SYSTEM --grid`: sweep a grid of initial states with every controller.

Prints a table per controller and writes summary.json, points.json, trajectories.npz,
report.md and the trajectory figures to the output folder. `--list` lists the system's
benchmarks. Bad input ends with a one-line error and exit code 2, before anything runs.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from pathlib import Path

from nsa import __version__, cli, report
from nsa.benchmark import DEFAULT_TAG, benchmark_files, load_benchmark
from nsa.cli import OneLineParser, UsageError, add_benchmark_options, configure
from nsa.core.errors import BenchmarkError
from nsa.run import results, scale
from nsa.run.backends import Backend
from nsa.run.manifest import Manifest
from nsa.systems import get_system

# Exit codes: 2 bad input (before anything runs), 3 rendering failed after the sweep, 4 a
# controller failed at run time (raised, or gave u of the wrong shape): its points are
# diverged with the reason, and every controller's results are written. 5: chunks still
# failed after their retries: the other controllers' results are written, the failed
# controllers' finished chunks kept, and `--resume OUT` completes the sweep.
CONTROLLER_FAILED = 4
CHUNKS_FAILED = 5


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m nsa.bench", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"nsa {__version__}")
    add_benchmark_options(p)
    p.add_argument("--grid", action="store_true", help="sweep the benchmark's grid")
    p.add_argument("--list", action="store_true", help="list the system's benchmarks")
    p.add_argument("--controllers", help="comma-separated labels (default: all of the file's)")
    cli.add_plugin_options(p)
    p.add_argument("--size", type=int, help="points per swept axis")
    p.add_argument(
        "--axis",
        action="append",
        default=[],
        metavar="NAME=MIN:MAX:NUM",
        help="sweep this state component over a range (file units, degrees)",
    )
    p.add_argument(
        "--samples",
        type=int,
        help="draw this many random initial states in the grid's box instead of the lattice",
    )
    p.add_argument("--seed", type=int, help="seed of --samples (default 0)")
    p.add_argument(
        "--tol",
        action="append",
        default=[],
        metavar="MEASURE=VALUE",
        help="convergence tolerance of an error measure, in its unit",
    )
    p.add_argument(
        "--out", type=Path, help="output folder (default runs/SYSTEM/BENCHMARK under this folder)"
    )
    p.add_argument(
        "--threads",
        type=int,
        help="simulation threads per process (0: all CPUs; default 0 here, 1 in each worker)",
    )
    add_scale_options(p)
    p.add_argument(
        "--record-mb", type=float, default=64.0, help="memory bound of the recorded trajectories"
    )
    p.add_argument(
        "--render",
        type=int,
        default=0,
        metavar="K",
        help="after the sweep, render videos of its K most telling runs",
    )
    p.add_argument(
        "--marginal",
        type=int,
        default=0,
        metavar="K",
        help="also run every start moved by 1e-9 of the grid's scale in K random directions, "
        "and report the points whose outcome changes (marginal); default 0: no check",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def add_scale_options(p: argparse.ArgumentParser) -> None:
    """How the sweep's chunks run (README, "Scaling out")."""
    p.add_argument(
        "--chunk-size",
        type=int,
        default=scale.DEFAULT_CHUNK_SIZE,
        metavar="N",
        help=f"initial states per chunk, the unit of work (default {scale.DEFAULT_CHUNK_SIZE})",
    )
    p.add_argument("--backend", choices=("local", "dask"), default="local", help="where chunks run")
    p.add_argument(
        "--workers",
        type=int,
        default=0,
        metavar="N",
        help="worker processes (local: 0, the default, runs here; dask: the LocalCluster's)",
    )
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="a Dask scheduler (default: a LocalCluster)"
    )
    p.add_argument(
        "--retries", type=int, default=2, help="retries of a failed chunk per run (default 2)"
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the interrupted sweep in DIR, with the options it was started with "
        "(its manifest records them)",
    )


def check_scale_options(args: argparse.Namespace) -> None:
    if args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be at least 1, got {args.chunk_size}")
    if args.workers < 0:
        raise UsageError(f"--workers must be 0 or more, got {args.workers}")
    if args.retries < 0:
        raise UsageError(f"--retries must be 0 or more, got {args.retries}")
    if args.scheduler is not None and args.backend != "dask":
        raise UsageError("--scheduler is for --backend dask")
    if args.resume is not None and args.out is not None and args.out != args.resume:
        raise UsageError("--resume DIR writes to DIR: give --out DIR or neither")


def listing(system_name: str) -> str:
    """One line per benchmark of the system: name, tags, description."""
    system = get_system(system_name)
    lines = []
    for name, path in benchmark_files(system).items():
        b = load_benchmark(path)
        default = " (default)" if DEFAULT_TAG in b.tags else ""
        lines.append(f"{name}{default}  [{', '.join(b.tags)}]  {b.description}")
    return "\n".join(lines) or f"{system.name}: no benchmark files in {system.benchmark_dir()}"


# How a run executes, not which sweep it is: a resumed run may set these anew; every other
# option it takes from the sweep's first command, and refuses a different value.
RUN_OPTIONS = (
    "resume",
    "out",
    "threads",
    "workers",
    "backend",
    "scheduler",
    "retries",
    "quiet",
    "render",
)


def resumed(args: argparse.Namespace) -> tuple[list[str], argparse.Namespace]:
    """The first run's arguments of the sweep in --resume DIR (its manifest records its
    command), with this run's RUN_OPTIONS; UsageError naming an option given here with
    another value than the first run's."""
    first_argv = Manifest.first_argv(args.resume)
    p = parser()
    first, defaults = p.parse_args(first_argv), p.parse_args([])
    names = {a.dest: (a.option_strings or [a.dest])[0] for a in p._actions}
    for dest, value in vars(args).items():
        if dest in RUN_OPTIONS or value == getattr(defaults, dest):
            continue  # not given here
        if value != getattr(first, dest):
            raise UsageError(
                f"--resume {args.resume}: {names[dest]} {value!r} differs from the sweep's "
                f"first run ({getattr(first, dest)!r}): python -m nsa.bench "
                f"{shlex.join(first_argv)}; leave it out or give that value"
            )
    return first_argv, argparse.Namespace(
        **{**vars(first), **{k: getattr(args, k) for k in RUN_OPTIONS}}
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        args = parser().parse_args(argv)
        if args.list:
            if args.system is None:
                raise UsageError("--list lists a system's benchmarks: which system?")
            print(listing(args.system))
            return 0
        if args.resume is not None:  # the sweep in DIR, as its first command made it
            argv, args = resumed(args)
        system, benchmark, benchmark_file = configure(args)
        if not args.grid:
            raise UsageError(
                "nothing to do: pass --grid to sweep the benchmark's grid "
                "(or --list to list the benchmarks)"
            )
        if args.render < 0:
            raise UsageError(f"--render needs K >= 0, got {args.render}")
        if args.threads is not None and args.threads < 0:
            raise UsageError(f"--threads must be 0 (all CPUs) or more, got {args.threads}")
        if args.marginal < 0:
            raise UsageError(f"--marginal needs K >= 0, got {args.marginal}")
        if not (math.isfinite(args.record_mb) and args.record_mb > 0):
            raise UsageError(f"--record-mb must be positive and finite, got {args.record_mb}")
        check_scale_options(args)
        out = args.resume or args.out or Path("runs") / system.name / benchmark.name
        results.check_writable(out)
        backend = Backend(args.backend, args.workers, args.scheduler)
        start = time.perf_counter()
        try:
            outcome = scale.run(
                system,
                benchmark,
                out,
                backend,
                chunk_size=args.chunk_size,
                retries=args.retries,
                resume=args.resume is not None,
                threads=args.threads,
                record_mb=args.record_mb,
                progress=not args.quiet,
                command=results.command_line(argv),
                benchmark_file=benchmark_file,
                marginal=args.marginal,
            )
        finally:
            backend.close()
    except BenchmarkError as err:
        print(f"nsa.bench: error: {err}", file=sys.stderr)
        return 2
    wall = time.perf_counter() - start
    rollouts, initial, stats = outcome.rollouts, outcome.initial, outcome.stats
    print(
        f"{stats['chunks']} chunks: {stats['reused']} finished before, {stats['ran']} run, "
        f"{stats['retried']} retried, {stats['failed']} failed, {stats['corrupt']} unreadable "
        f"result files recomputed, {stats['stale_removed']} stale temporary files removed"
    )
    for cid, error in outcome.failed.items():
        print(f"nsa.bench: error: chunk {cid} failed: {error}", file=sys.stderr)
    if outcome.summary is None:
        print(f"nsa.bench: no controller finished; resume with --resume {out}", file=sys.stderr)
        return CHUNKS_FAILED
    summary = outcome.summary
    summary["command"] = results.command_line(argv)
    results.write(out, summary, initial, rollouts)
    report.write(out)
    print(report.table(summary))
    print(
        f"\n{len(initial)} points x {len(rollouts)} controllers in {wall:.1f} s; results in {out}/"
    )
    if outcome.failed:
        print(
            f"nsa.bench: error: {len(outcome.failed)} chunks failed; the finished "
            f"controllers' results are in {out}/; complete them with --resume {out}",
            file=sys.stderr,
        )
        return CHUNKS_FAILED
    failed = {label: r.error for label, r in rollouts.items() if r.error is not None}
    for label, error in failed.items():
        print(
            f"nsa.bench: error: {label}: {error}; the other controllers' results are in {out}/",
            file=sys.stderr,
        )
    if args.render:
        code = render_after(out, args.render, args.system)
        if code:
            return code
    return CONTROLLER_FAILED if failed else 0


def render_after(out: Path, k: int, system_name: str) -> int:
    """Videos of a finished sweep, as a separate step: the results are already written, so a
    failure here loses nothing; it is reported in one line, exit code 3."""
    try:
        from nsa.render import render_sweep  # OpenGL is loaded only when asked for

        paths = render_sweep(out, k, system_name)
    except Exception as err:  # any rendering failure; the sweep's results stand
        print(f"nsa.bench: rendering failed, results kept in {out}/: {err}", file=sys.stderr)
        return 3
    print(f"{len(paths)} videos in {out / 'videos'}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
