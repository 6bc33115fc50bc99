"""`python -m nsa.render SYSTEM --controller NAME`: a video of a closed-loop run.

The target, gains, tolerances and horizon come from the benchmark file. The video shows the
robot, a green ghost at the target, the path so far (red), the null-space line of J+ at the
target (blue) where the system has one, and the time and error. `render_sweep` picks the
most telling runs of a finished sweep and renders them. Bad input ends with a one-line
error and exit code 2; an OpenGL back end that does not start, with exit code 3.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from nsa.benchmark import benchmark_from_dict
from nsa.cli import OneLineParser, UsageError, add_benchmark_options, configure
from nsa.core.errors import BenchmarkError
from nsa.outputs import video
from nsa.run.results import check_writable, read_points, read_summary
from nsa.systems import System, get_system, system_ref


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m nsa.render", description=__doc__.splitlines()[0])
    add_benchmark_options(p)
    p.add_argument(
        "--controller",
        dest="controllers",
        metavar="NAME[,NAME...]",
        help="the controller to run; with --side-by-side, several "
        "(default then: all of the benchmark's)",
    )
    p.add_argument(
        "--side-by-side",
        action="store_true",
        help="one panel per controller, all from the same initial state",
    )
    p.add_argument(
        "--x0",
        help="initial state, comma-separated in file units (degrees for "
        "angles); write --x0=-2,-2,90 when it starts with a minus. "
        "Default: the grid's first point",
    )
    p.add_argument("--out", type=Path, help="MP4 file (default runs/SYSTEM/videos/NAME.mp4)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per simulated second")
    p.add_argument("--width", type=int, default=640, help="panel width in pixels")
    p.add_argument("--height", type=int, default=480, help="panel height in pixels")
    p.add_argument(
        "--camera",
        help="a camera of the model (default: a view from above that frames the whole motion)",
    )
    # What nsa.bench.configure reads but a single run does not change.
    p.set_defaults(size=None, axis=[], samples=None, seed=None, tol=[], list=False)
    return p


def parse_state(text: str, system: System) -> np.ndarray:
    """An initial condition written V1,V2,... in file units, as internal units."""
    names = system.initial_names
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        values = np.array([])
    if len(values) != len(names) or not np.isfinite(values).all():
        raise UsageError(
            f"--x0 needs {len(names)} finite numbers {','.join(names)} (degrees "
            f"for angles), got {text!r}"
        )
    x0 = system.to_internal(values)
    system.check_state(x0[None], "--x0")
    return x0


def _check(args, system: System, names: list[str]) -> None:
    if len(names) > 1 and not args.side_by_side:
        raise UsageError("several controllers need --side-by-side")
    if not 1 <= args.fps <= 240:  # what ffmpeg and players take
        raise UsageError(f"--fps must be between 1 and 240, got {args.fps}")
    try:
        video.check_size(system.model, args.width, args.height)
    except ValueError as err:
        raise UsageError(str(err)) from None
    model = system.model
    if args.camera is not None and args.camera not in [
        model.camera(i).name for i in range(model.ncam)
    ]:
        raise UsageError(
            f"no camera {args.camera!r} in the model; it has: "
            f"{', '.join(model.camera(i).name for i in range(model.ncam)) or 'none'}"
        )


def main(argv: list[str] | None = None) -> int:
    try:
        args = parser().parse_args(argv)
        if args.controllers is None and not args.side_by_side:
            raise UsageError("choose a controller with --controller NAME")
        system, benchmark, _ = configure(args)
        names = list(benchmark.controllers)
        _check(args, system, names)
        x0 = (
            parse_state(args.x0, system)
            if args.x0 is not None
            else benchmark.initial_states(system)[0]
        )
        out = args.out or (
            Path("runs") / system.name / benchmark.name / "videos" / f"{'_'.join(names)}.mp4"
        )
        if out.suffix != ".mp4":
            raise UsageError(f"--out must be an .mp4 file, got {out}")
        check_writable(out.parent)
    except BenchmarkError as err:
        print(f"nsa.render: error: {err}", file=sys.stderr)
        return 2
    try:  # before simulating: a missing OpenGL should not cost a rollout
        renderer = video.open_renderer(system.model, args.width, args.height)
    except video.GLError as err:
        print(f"nsa.render: error: {err}", file=sys.stderr)
        return 3
    target, tolerance = benchmark.target_state(system), benchmark.tolerances(system)
    recordings = [
        video.record(
            system,
            c,
            x0,
            target,
            benchmark.horizon,
            tolerance,
            args.fps,
            benchmark.sensing,
            label,
            benchmark.limiting(label),
        )
        for label, c in benchmark.build_controllers().items()
    ]
    count = video.write(
        out,
        video.frames(recordings, system, target, renderer, args.camera or system.drawing.camera),
        args.fps,
    )
    renderer.close()
    print(f"{out}: {count} frames, {args.width * len(recordings)}x{args.height}, {args.fps:g} fps")
    return 0


# Kinds of telling runs, most telling first; each ranks a controller's points.
def _ranked(records: dict[str, np.ndarray], tolerance: np.ndarray) -> dict[str, np.ndarray]:
    converged, diverged = records["converged"], records["diverged"]
    error = (records["final_error"] / tolerance).max(axis=1)  # in tolerances, any measure
    time = records["time_to_converge"]
    trapped = np.flatnonzero(~converged & ~diverged)
    done = np.flatnonzero(converged)
    return {
        "diverged": np.flatnonzero(diverged),
        "worst-trap": trapped[np.argsort(-error[trapped], kind="stable")],
        "slowest": done[np.argsort(-time[done], kind="stable")],
    }


def telling_runs(points: dict, k: int, tolerance: np.ndarray) -> list[tuple[str, int, str]]:
    """The k most telling (controller, point index, kind) of a sweep: each controller's
    diverged runs, then its worst trap (largest final error, in multiples of its measure's
    tolerance, while not converged), then its slowest convergence; round-robin over these
    so that k = 3 shows three kinds."""
    ranked = {name: _ranked(rec, tolerance) for name, rec in points["controllers"].items()}
    queues = [
        (name, kind, list(ranked[name][kind]))
        for kind in ("diverged", "worst-trap", "slowest")
        for name in ranked
    ]
    chosen, seen = [], set()
    while len(chosen) < k and any(q for _, _, q in queues):
        for name, kind, queue in queues:
            while queue and (name, queue[0]) in seen:
                queue.pop(0)
            if queue and len(chosen) < k:
                chosen.append((name, int(queue[0]), kind))
                seen.add((name, queue.pop(0)))
    return chosen


def render_sweep(
    out_dir: Path,
    k: int,
    system_name: str,
    *,
    fps: float = 30.0,
    width: int = 480,
    height: int = 360,
) -> list[Path]:
    """Render the k most telling runs of the sweep whose results are in `out_dir`.

    Reads out_dir/summary.json (target, horizon, tolerances, gains: the sweep's own, with
    its overrides) and out_dir/points.json (per-point outcomes and initial states), picks
    runs with `telling_runs`, re-simulates each from its initial state and writes
    out_dir/videos/NN_CONTROLLER_KIND_pINDEX.mp4 (the chosen controller's panel first, then
    the other controllers from the same start, side by side) and out_dir/videos/index.md.
    Returns the video paths. Raises video.GLError if OpenGL does not start, ValueError if
    the results are not of `system_name`.
    """
    out_dir = Path(out_dir)
    summary, points = read_summary(out_dir), read_points(out_dir)
    cls = get_system(system_name)
    if summary["system_ref"] != system_ref(cls):
        raise ValueError(f"{out_dir} holds results of {summary['system']!r}, not {cls.name!r}")
    benchmark = benchmark_from_dict(summary["benchmark"], str(out_dir / "summary.json"))
    system = benchmark.make_system(cls)
    target, tolerance = benchmark.target_state(system), benchmark.tolerances(system)
    controllers = benchmark.build_controllers()
    renderer = video.open_renderer(system.model, width, height)
    paths = []
    index = [
        "| video | why | initial state | final error | re-run agrees |",
        "|---|---|---|---|---|",
    ]
    for n, (name, i, kind) in enumerate(telling_runs(points, k, tolerance)):
        x0 = system.to_internal(points["initial"][i])
        order = [name] + [c for c in controllers if c != name]
        recordings = [
            video.record(
                system,
                controllers[c],
                x0,
                target,
                benchmark.horizon,
                tolerance,
                fps,
                benchmark.sensing,
                c,
                benchmark.limiting(c),
            )
            for c in order
        ]
        path = out_dir / "videos" / f"{n:02d}_{name}_{kind}_p{i}.mp4"
        video.write(
            path, video.frames(recordings, system, target, renderer, system.drawing.camera), fps
        )
        paths.append(path)
        err = points["controllers"][name]["final_error"][i]
        # The video re-simulates with today's code: say if it no longer matches the sweep.
        agrees = (
            recordings[0].diverged
            if np.isnan(err).all()
            else np.allclose(recordings[0].final_error, err, rtol=1e-6, atol=1e-9)
        )
        errors = ", ".join(f"{m.name} {e:.3g} {m.unit}" for m, e in zip(system.measures, err))
        index.append(
            f"| [{path.name}]({path.name}) | {name}: {kind} | "
            f"{json.dumps(points['initial'][i].tolist())} | {errors} | "
            f"{'yes' if agrees else 'no: the code changed since the sweep'} |"
        )
    renderer.close()
    if paths:
        (out_dir / "videos" / "index.md").write_text(
            f"# {system.name}: the {len(paths)} most telling runs\n\n"
            "Each video: the named controller first, the others from the same start "
            "beside it.\n\n" + "\n".join(index) + "\n"
        )
    return paths


if __name__ == "__main__":
    sys.exit(main())
