"""Regenerate results/figures/ from committed sweep results, without simulating anything.

    python scripts/reproduce_figures.py [--results results] [--out results/figures]

One figure in the spirit of each of the seed paper's Figs. 1-5, drawn from
RESULTS/SYSTEM/BENCHMARK/{summary.json, points.json, trajectories.npz} as `python -m
nsa.bench SYSTEM --benchmark BENCHMARK --grid --out RESULTS/SYSTEM/BENCHMARK` writes them,
and a convergence map per benchmark with results.
Figures of systems that are not implemented yet are skipped with a message; README.md in
the output folder lists every figure, what it shows and the commands that made it. Exit
code 1 if an implemented system's results are missing.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nsa.benchmark import benchmark_files
from nsa.outputs import plots
from nsa.run import results
from nsa.systems import System, get_system, system_names

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Figure:
    name: str
    system: str  # its registered name, once its issue is done
    benchmark: str  # which of its benchmarks
    controllers: tuple[str, ...]  # one panel each
    shows: str
    issue: str  # the issue that brings the system
    # only the points whose initial components (file units) have these values, e.g. one
    # current of a grid that sweeps several: the same starts under the same conditions
    where: tuple[tuple[str, float], ...] = ()
    # "plane": paths in the system's plane; "time": every state component over time from
    # the first start that `where` selects, the first controller thick, the second thin
    kind: str = "plane"


FIGURES = (
    Figure(
        "fig1",
        "unicycle",
        "paper",
        ("ikc",),
        "IKC on the unicycle: the paths stall on the null-space line of J+ at the target",
        "unicycle",
    ),
    Figure(
        "fig2",
        "unicycle",
        "paper",
        ("nsa",),
        "NSA on the unicycle: the paths leave the null-space line and reach the target",
        "unicycle",
    ),
    Figure(
        "fig3",
        "underwater_vehicle",
        "current",
        ("ikc", "psc"),
        "the REMUS 100 in a uniform current of 0.3 m/s from 135 deg (arrows), 0.21 m/s "
        "of it across the target heading: IKC and PSC (NSA with the drift) paths from the "
        "same 16 starts",
        "underwater vehicle",
        (("current_speed", 0.3), ("current_direction", 135.0)),
    ),
    Figure(
        "fig4",
        "floating_arm",
        "default",
        ("nsa", "nsa_qp"),
        "the 7-D example (a floating base with a 4-joint arm and 2 reaction wheels): the 7 "
        "state components over time from one start, NSA (7-D cross product) thick, NSA-QP "
        "thin",
        "floating arm",
        (
            ("rx", 30.0),
            ("ry", -30.0),
            ("rz", 30.0),
            ("shoulder_yaw", 45.0),
            ("elbow", 60.0),
        ),
        kind="time",
    ),
    Figure(
        "fig5",
        "underwater_heave",
        "default",
        ("nsa", "ikc"),
        "Example 2, the 4-state, 3-input underwater vehicle with heave: x, y, z and heading "
        "over time from one start, (-4 m, 4 m, 2 m, 90 deg), NSA in its skew-symmetric "
        "form thick, IKC thin",
        "underwater vehicle with heave",
        (("x", -4.0), ("y", 4.0), ("z", 2.0), ("heading", 90.0)),
        kind="time",
    ),
)


class Missing(Exception):
    """Results that an implemented system's figure needs are not there."""


@dataclass
class Sweep:
    """One system's committed results, read once."""

    system: System
    summary: dict
    points: dict
    trajectories: dict[str, np.ndarray]
    command: str  # the benchmark command that made them
    folder: str = ""  # RESULTS/SYSTEM/<folder>: the benchmark's name

    @property
    def name(self) -> str:
        # results written before summaries named their benchmark: the folder names it
        return self.summary["benchmark"].get("name", self.folder)

    @classmethod
    def read(cls, folder: Path, system_class: type[System]) -> Sweep:
        if not (folder / "summary.json").exists():
            raise Missing(
                f"no results in {folder}: run `python -m nsa.bench "
                f"{system_class.name} --benchmark {folder.name} --grid --out "
                f"{folder}`"
            )
        summary = results.read_summary(folder)
        # with the benchmark's parameters (e.g. the kind of current), as the sweep ran
        system = system_class(params=summary["benchmark"].get("parameters") or None)
        return cls(
            system,
            summary,
            results.read_points(folder),
            results.read_trajectories(folder),
            summary["command"],
            folder.name,
        )

    def target(self) -> np.ndarray:
        """In file units, as the trajectories are plotted."""
        t = self.summary["benchmark"]["target"]
        return np.array([t[s] for s in self.system.state_names])


def trajectory_figure(fig: Figure, sweep: Sweep, out: Path) -> Path:
    """The figure's controllers' paths in the system's plane of state components."""
    system = sweep.system
    target = sweep.target()
    line = system.null_space_line(system.to_internal(target))
    plane = list(system.drawing.plane)
    initial = sweep.points["initial"]
    keep = np.ones(len(initial), dtype=bool)
    for name, value in fig.where:
        keep &= np.isclose(initial[:, system.initial_names.index(name)], value)
    if not keep.any():
        raise Missing(
            f"{fig.name}: no point of {fig.system}/{fig.benchmark} has "
            + ", ".join(f"{k} = {v:g}" for k, v in fig.where)
        )
    panels = []
    for c in fig.controllers:
        if c not in sweep.trajectories:
            raise Missing(
                f"{fig.name}: no {c} results for {fig.system}; run its sweep "
                f"with --controllers {','.join(fig.controllers)}"
            )
        rec = sweep.points["controllers"][c]
        trajectory = sweep.trajectories[c][keep][..., plane]
        seen = trajectory[np.isfinite(trajectory[..., 0])]
        # the system's arrows (world x-y, the plane of the systems that draw them) over the
        # region of the paths, for the first selected start: all share the `where` values
        lo, hi = np.r_[seen.min(axis=0), 0.0], np.r_[seen.max(axis=0), 0.0]
        arrows = system.video_arrows(system.to_internal(initial[np.flatnonzero(keep)[0]]), lo, hi)
        converged = rec["converged"][keep]
        panels.append(
            dict(
                trajectory=trajectory,
                target=target[plane],
                converged=converged,
                diverged=rec["diverged"][keep],
                null_line=line,
                arrows=None if arrows is None else arrows[..., :2],
                title=f"{fig.system}: {c}, {converged.sum()} of {keep.sum()} converged",
            )
        )
    path = out / f"{fig.name}_{fig.system}.png"
    plots.panels_figure(
        path,
        plots.plane_trajectories,
        panels,
        sweep.system.state_label(plane[0]),
        sweep.system.state_label(plane[1]),
    )
    return path


def time_figure(fig: Figure, sweep: Sweep, out: Path) -> Path:
    """The state over time from the first start `fig.where` selects: the first controller
    in thick lines, the second in thin ones (the seed's Fig. 4)."""
    system = sweep.system
    initial = sweep.points["initial"]
    keep = np.ones(len(initial), dtype=bool)
    for name, value in fig.where:
        keep &= np.isclose(initial[:, system.initial_names.index(name)], value)
    if not keep.any():
        raise Missing(f"{fig.name}: no point of {fig.system}/{fig.benchmark} is the start")
    i = int(np.flatnonzero(keep)[0])
    missing = [c for c in fig.controllers if c not in sweep.trajectories]
    if missing:
        raise Missing(f"{fig.name}: no {', '.join(missing)} results for {fig.system}")
    thick, thin = (sweep.trajectories[c][i] for c in fig.controllers[:2])  # file units
    done = [
        "converged" if sweep.points["controllers"][c]["converged"][i] else "not converged"
        for c in fig.controllers[:2]
    ]
    start = ", ".join(f"{n} {v:g}" for n, v in zip(system.initial_names, initial[i]))
    path = out / f"{fig.name}_{fig.system}.png"
    plots.state_histories(
        path,
        sweep.trajectories["times"],
        thick,
        thin,
        [system.state_label(k) for k in range(system.n)],
        sweep.target(),
        f"{fig.system}: {fig.controllers[0]} ({done[0]}) and {fig.controllers[1]} "
        f"({done[1]})\nfrom {start}",
        fig.controllers[:2],
        list(system.angular),
    )
    return path


def convergence_figure(sweep: Sweep, out: Path) -> Path:
    """The grid of initial states coloured by time to converge, one panel per controller."""
    names = sweep.system.initial_names
    swept = [  # the swept state components (a swept model parameter is no axis here)
        names.index(k)
        for k, v in sweep.summary["grid"]["components"].items()
        if isinstance(v, dict) and k in names
    ]
    axes = (swept + [i for i in range(len(names)) if i not in swept])[:2]
    horizon = sweep.summary["benchmark"]["horizon"]
    panels = []
    for c, rec in sweep.points["controllers"].items():
        panels.append(
            dict(
                initial=sweep.points["initial"][:, axes],
                time=rec["time_to_converge"],
                converged=rec["converged"],
                diverged=rec["diverged"],
                vmax=horizon,
                title=f"{sweep.system.name}/{sweep.name}: {c}",
            )
        )
    path = out / f"convergence_{sweep.system.name}_{sweep.name}.png"
    plots.panels_figure(
        path,
        plots.convergence_map,
        panels,
        sweep.system.state_label(axes[0]),
        sweep.system.state_label(axes[1]),
    )
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--results",
        type=Path,
        default=Path("results"),
        help="folder of RESULTS/SYSTEM/BENCHMARK sweep results (default results)",
    )
    p.add_argument("--out", type=Path, help="figure folder (default RESULTS/figures)")
    args = p.parse_args(argv)
    out = args.out or args.results / "figures"
    out.mkdir(parents=True, exist_ok=True)
    me = " ".join(["python scripts/reproduce_figures.py", *(argv or sys.argv[1:])])

    sweeps: dict[tuple[str, str], Sweep | Missing] = {}
    for name, cls in ((n, get_system(n)) for n in system_names()):
        for benchmark in benchmark_files(cls):
            try:
                sweeps[name, benchmark] = Sweep.read(args.results / name / benchmark, cls)
            except Missing as err:
                sweeps[name, benchmark] = err

    rows, failed = [], False

    def made(sweep: Sweep) -> str:
        return f"`{me}` from the results of `{sweep.command}`"

    for fig in FIGURES:
        sweep = sweeps.get((fig.system, fig.benchmark))
        if fig.system not in system_names():
            print(f"{fig.name}: skipped, waits for the {fig.issue} issue")
            rows.append((fig.name, fig.shows, f"waits for the {fig.issue} issue"))
            continue
        try:
            if sweep is None:
                raise Missing(f"{fig.system} has no benchmark {fig.benchmark!r}")
            if isinstance(sweep, Missing):
                raise sweep
            draw = time_figure if fig.kind == "time" else trajectory_figure
            path = draw(fig, sweep, out)
        except Missing as err:
            print(f"{fig.name}: error: {err}", file=sys.stderr)
            rows.append((fig.name, fig.shows, f"missing: {err}"))
            failed = True
            continue
        print(f"{fig.name}: {path}")
        rows.append((f"[{fig.name}]({path.name})", fig.shows, made(sweep)))
    for (name, benchmark), sweep in sweeps.items():
        if isinstance(sweep, Sweep):
            path = convergence_figure(sweep, out)
            print(f"convergence map: {path}")
            rows.append(
                (
                    f"[convergence, {name}/{benchmark}]({path.name})",
                    f"{name}/{benchmark}: the grid of initial states coloured by time to "
                    "converge, per controller; red x: not converged, black triangle: "
                    "diverged",
                    made(sweep),
                )
            )

    table = ["| figure | what it shows | made by |", "|---|---|---|"]
    table += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    (out / "README.md").write_text(
        "# Figures\n\nIn the spirit of the seed paper's Figs. 1-5, drawn from the committed "
        f"sweep results by `{me}` (generated: edit the script, not this file).\n\n"
        + "\n".join(table)
        + "\n"
    )
    print(f"index: {out / 'README.md'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
