"""`python -m nsa.report DIR`: the report of a sweep, rebuilt from its result files alone.

report.md has a header (date, git commit, CPU, package versions, the hashes of the MJCF and
of the benchmark file), the per-controller table and the trajectory figures, which are drawn
anew from points.json and trajectories.npz. `--by NAME` groups the results by a swept name
instead (nsa.outputs.groups): the convergence rate per value, and convergence_by_NAME.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from nsa.core.errors import BenchmarkError
from nsa.outputs import groups, plots
from nsa.run import results
from nsa.systems import get_system


def fmt(v, spec=".3g") -> str:
    return "-" if v is None else format(v, spec)


def table(summary: dict) -> str:
    """The per-controller table, as Markdown (it reads as plain text too)."""
    units = summary["units"]
    head = ["controller", "converged", "diverged", "t50 [s]", "t90 [s]"]
    for m, u in units.items():
        head.append(f"{m} error p50/p90/max [{u}]")
    window = all("neighbourhood" in s for s in summary["controllers"].values())
    if window:  # Delta: the measure's max over the last quarter of the horizon
        head += [f"{m} Delta p50/p90/max [{u}]" for m, u in units.items()]
        head.append("t reach 2 Delta p50 [s]")  # or the tolerance (metrics)
    head += ["effort median [J]", "saturated steps"]
    checked = any(s.get("marginal") is not None for s in summary["controllers"].values())
    if checked:  # whether each outcome survives its start moved by 1e-9 (nsa.run.marginal)
        head.append("robust / marginal")
    ceiling = summary.get("ceiling")
    ceiling = ceiling if ceiling and ceiling.get("current") else None  # stale, or missing
    if ceiling:  # the share of the starts that any path reaches (nsa.benchmark.ceiling)
        head.insert(2, "of ceiling")
    rows = []
    for name, s in summary["controllers"].items():
        row = [
            name,
            f"{100 * s['converged_fraction']:.1f}% ({s['converged']}/{s['n']})",
            str(s["diverged"]),
            fmt(s["time_to_converge"]["median"]),
            fmt(s["time_to_converge"]["p90"]),
        ]
        for m in units:
            fe = s["final_error"][m]
            row.append("/".join(fmt(fe[q]) for q in ("p50", "p90", "max")))
        if window:
            row += [
                "/".join(fmt(s["neighbourhood"][m][q]) for q in ("p50", "p90", "max"))
                for m in units
            ]
            row.append(fmt(s["time_to_neighbourhood"]["median"]))
        row += [
            fmt(s["effort"]["median"]),
            "-" if s["saturation"] is None else f"{100 * s['saturation']:.1f}%",
        ]
        if checked:
            k = s.get("marginal")
            row.append("-" if k is None else f"{s['n'] - k['n']} / {k['n']}")
        if ceiling:
            share = s.get("share_of_ceiling")
            row.insert(2, "-" if share is None else f"{100 * share:.1f}%")
        rows.append(row)
    if ceiling:
        row = ["**ceiling**", f"{_percent(ceiling['converged_fraction'])} "
               f"({ceiling['converged']}/{ceiling['n']})", "100%"]  # fmt: skip
        rows.append(row + ["-"] * (len(head) - len(row)))
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _percent(fraction: float | None) -> str:
    return "-" if fraction is None else f"{100 * fraction:.1f}%"


def ceiling_lines(summary: dict) -> list[str]:
    """What the ceiling row means, who raised it, and the starts nobody reached."""
    c = summary.get("ceiling")
    if not c:
        return []
    if "missing" in c:
        return [
            "",
            f"This benchmark's ceiling, `{c['file']}`, is not planned yet: `{c['missing']}`.",
            "",
        ]
    if not c["current"]:
        return [
            "",
            f"The ceiling file `{c['file']}` was planned for another task (grid, horizon, "
            "tolerance, limits or model): it does not apply to this run, and no share of it "
            "is given.",
            "",
        ]
    p = c["planner"]
    lines = [
        f"The ceiling is the share of the starts that some input path brings to the target by "
        f"this benchmark's rule: {c['planner_converged']} found by the planner "
        f"(`{c['file']}`: {p['method']}; {p['knots']} vertices, {p['iterations']} "
        f"iterations, {p['restarts']} shots per start, over {p.get('runs', 1)} runs), "
        "with every start a controller reached beyond them. A controller's share is of "
        "that ceiling.",
    ]
    if c["uncovered"]:
        lines.append(f"{c['uncovered']} of this sweep's starts are not in the ceiling file.")
    for label, k in c["raised_by"].items():
        lines.append(f"- {label} raised the ceiling: it reached {k} starts the planner did not.")
    if c["unreached"]:
        names = ", ".join(c["components"])
        starts = "; ".join("(" + ", ".join(f"{v:.4g}" for v in s) + ")" for s in c["unreached"])
        lines.append(
            f"\n<details><summary>The {len(c['unreached'])} starts nobody reached "
            f"({names})</summary>\n\n{starts}\n\n</details>"
        )
    return ["", *lines, ""]


def drift_table(summary: dict) -> list[str]:
    """Delta and convergence by the drift at the target that lies in the null space of J+
    (metrics.by_null_drift), one row per size of it, every controller side by side: what a
    drift benchmark headlines. Nothing where no point has such a drift."""
    per = {k: s["by_null_drift"] for k, s in summary["controllers"].items() if "by_null_drift" in s}
    if not per:
        return []
    first = next(iter(summary["units"]))
    unit = summary["units"][first]
    head = [f"drift in the null space [{unit}/s]", "points"]
    head += [f"{k} {first} Delta p50 [{unit}]" for k in per] + [f"{k} converged" for k in per]
    rows = []
    for i, row in enumerate(next(iter(per.values()))):
        cells = [fmt(row["null_drift"]), str(row["n"])]
        cells += [fmt(g[i]["neighbourhood_p50"][first]) for g in per.values()]
        cells += [f"{g[i]['converged']}/{g[i]['n']}" for g in per.values()]
        rows.append(cells)
    return [
        "Where the drift at the target has a part in the null space of J+, no input cancels",
        "it: a controller holds a neighbourhood (Delta), not the target, and such points are",
        "not counted as converged. By the size of that part (for a current, its component",
        "across the target heading):",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
        *("| " + " | ".join(r) + " |" for r in rows),
        "",
    ]


def header(summary: dict) -> list[str]:
    p, v, m = summary["provenance"], summary["versions"], summary["machine"]
    b = summary["benchmark"]
    return [
        f"- date: {p['date']}; code: git {p['git_commit'] or '(not a git checkout)'}",
        f"- machine: {m['cpu_model']}, {m['cpus']} CPUs, {m['platform']}",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items()),
        f"- model: {p['model_file']} (sha256 {(p['model_sha256'] or '-')[:16]}); benchmark: "
        f"{p['benchmark_file'] or '(from a summary)'}"
        + (f" (sha256 {p['benchmark_sha256'][:16]})" if p["benchmark_sha256"] else ""),
        f"- target: {b['target']}; horizon {b['horizon']} s; tolerances {b['tolerance']} "
        f"({summary['units']}), held to the end of the horizon",
        f"- grid: {b['grid']['components']}"
        + (
            f", {b['grid']['samples']} random samples (seed {b['grid']['seed']})"
            if b["grid"]["samples"]
            else ""
        ),
        f"- sensing: {b['sensing']}",
    ]


def markdown(summary: dict) -> str:
    """report.md, from summary.json alone."""
    b = summary["benchmark"]
    n = next(iter(summary["controllers"].values()))["n"]
    lines = [
        f"# {summary['system']} / {b['name']}: convergence over {n} initial states",
        "",
        f"{b['description']}." if b["description"] else "",
        "",
        f"The sweep `{summary['command']}` wrote this folder; this page is rendered from its "
        "`summary.json` (`python -m nsa.report DIR` rebuilds it).",
        "",
        *header(summary),
        "",
        table(summary),
        *ceiling_lines(summary),
        "",
        *drift_table(summary),
    ]
    for name, s in summary["controllers"].items():
        if s["null_line_distance"]:
            d = s["null_line_distance"]
            lines.append(
                f"- {name}: terminal states lie within {d['max']:.3g} "
                f"(median {d['median']:.3g}) of the null-space line."
            )
        for reason, count in s.get("failures", {}).items():
            lines.append(f"- {name}: {count} diverged: {reason}")
        if s.get("marginal") and s["marginal"]["n"]:
            names = ", ".join(s["marginal"]["components"])
            starts = "; ".join(
                "(" + ", ".join(f"{v:.4g}" for v in p) + ")" for p in s["marginal"]["points"]
            )
            lines.append(
                f"- {name}: {s['marginal']['n']} marginal points, whose outcome changes with "
                f"the start moved by 1e-9 of the grid's scale, ({names}) = {starts}"
            )
        for reason, count in s.get("scored_failure", {}).items():
            lines.append(f"- {name}: {count} points failed where they were scored: {reason}")
        for reason, count in s.get("unreachable", {}).items():
            lines.append(
                f"- {name}: {count} points cannot hold the target ({reason}): "
                "reported, not counted as converged"
            )
    if any(s.get("scored") for s in summary["controllers"].values()):
        lines.append(f"\n![the error where each run was scored]({SCORED_FIGURE})")
    for name in summary["controllers"]:
        lines.append(f"\n![{name}](trajectories_{name}.png)")
    return "\n".join(lines) + "\n"


# A trajectory figure draws at most this many runs, evenly spaced over the sweep: more lines
# than that read as a blot, and drawing 10^5 of them costs more memory than the sweep.
MAX_DRAWN_RUNS = 2000


def drawn_runs(n: int, most: int = MAX_DRAWN_RUNS) -> np.ndarray:
    """The indices of the runs a trajectory figure of n runs draws: all, or `most` of them
    evenly spaced, the first and the last included."""
    return np.unique(np.linspace(0, n - 1, min(n, most)).astype(int))


def write_figures(out: Path, summary: dict) -> None:
    """The trajectory figure of every controller, from the written result files."""
    system = get_system(summary["system_ref"])()
    trajectories = results.read_trajectories(out)
    points = results.read_points(out)
    target = np.array([summary["benchmark"]["target"][s] for s in system.state_names])
    line = system.null_space_line(system.to_internal(target))
    a, b = system.drawing.plane
    for name in summary["controllers"]:
        rec = points["controllers"][name]
        n = len(rec["converged"])
        drawn = drawn_runs(n)
        subset = "" if len(drawn) == n else f" ({len(drawn)} of {n} runs drawn)"
        plots.panels_figure(
            out / f"trajectories_{name}.png",
            plots.plane_trajectories,
            [
                dict(
                    trajectory=trajectories[name][drawn][..., [a, b]],
                    target=target[[a, b]],
                    converged=np.asarray(rec["converged"])[drawn],
                    diverged=np.asarray(rec["diverged"])[drawn],
                    null_line=line,
                    title=f"{system.name}: {name}, "
                    f"{100 * summary['controllers'][name]['converged_fraction']:.1f}% "
                    f"converged{subset}",
                )
            ],
            xlabel=system.state_label(a),
            ylabel=system.state_label(b),
        )
    if scored_runs(points):
        measure, unit = next(iter(summary["units"].items()))
        plots.error_histograms(
            out / SCORED_FIGURE,
            {
                name: np.asarray(rec["final_error"], dtype=float)[:, 0]
                for name, rec in points["controllers"].items()
            },
            summary["benchmark"]["tolerance"][measure],
            unit,
            f"{system.name} / {summary['benchmark']['name']}: {measure} error where scored",
        )


SCORED_FIGURE = "scored_error.png"


def scored_runs(points: dict) -> bool:
    """Whether any run of the sweep was scored before its horizon (a touchdown)."""
    return any(np.asarray(rec.get("scored", [])).any() for rec in points["controllers"].values())


def write(out: Path) -> Path:
    """Rebuild report.md and the figures of the sweep in `out`; the report's path."""
    summary = results.read_summary(out)
    write_figures(out, summary)
    path = Path(out) / "report.md"
    results.write_atomic(path, markdown(summary))
    return path


def write_by(out: Path, by: str) -> Path:
    """Print the convergence rate (and median Delta) per value of the swept name `by`
    and write it, by_NAME.md, with the rate drawn against the value, one line per
    controller: convergence_by_NAME.png. `by` = "A,B", two swept grid axes: the rate per
    pair of values, a table and a coloured grid per controller (by_A_B.md,
    convergence_by_A_B.png). The figure's path."""
    summary = results.read_summary(out)
    names = by.split(",")
    title = f"{summary['system']} / {summary['benchmark']['name']}: convergence by {by}"
    path = Path(out) / f"convergence_by_{'_'.join(names)}.png"
    if len(names) == 1:
        lines = groups.convergence_by(out, summary, by)
        text = groups.table(by, lines)
        plots.convergence_against(path, by, lines, title)
    else:
        lines = groups.convergence_by_pair(out, summary, names)
        text = groups.pair_table(names, lines)
        plots.convergence_grid(path, names, lines, title)
    print(text)
    results.write_atomic(
        Path(out) / f"by_{'_'.join(names)}.md",
        f"Made by `python -m nsa.report {out} --by {by}` from its points.json.\n\n{text}\n",
    )
    return path


USAGE = "usage: python -m nsa.report DIR [--by NAME | --by A,B] (a folder that nsa.bench wrote)"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    by = None
    if len(args) == 3 and args[1] == "--by":
        args, by = args[:1], args[2]
    if len(args) != 1 or args[0].startswith("-"):
        print(USAGE, file=sys.stderr)
        return 2
    out = Path(args[0])
    try:
        if not (out / "summary.json").is_file():
            raise BenchmarkError(f"{out} holds no summary.json: not a folder of nsa.bench")
        print(write(out) if by is None else write_by(out, by))
    except (BenchmarkError, KeyError, ValueError) as err:
        print(f"nsa.report: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
