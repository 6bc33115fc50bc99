"""One tuning procedure for every controller of a benchmark: a small gain sweep on random
starts disjoint from the reported lattice, one stated objective.

    python scripts/tune.py [--system unicycle] [--benchmark baselines] [--samples 32]
                           [--seed 101]

Each controller label gets the candidates of CANDIDATES[system] (its gains in the benchmark file,
with the listed ones replaced), all run on the same `--samples` random initial states drawn
uniformly in the benchmark grid's box (seed `--seed`: the reported grid is a lattice, so the
two sets share no point), with the benchmark's horizon, tolerances, limits and sensing.
Objective, the same for all: the most converged starts; among those within one start of the
best, the lowest median time to converge, then the smallest median Delta (which alone
decides where no start can converge: a current across the heading). Writes
results/SYSTEM/BENCHMARK/tuning.json and tuning.md; the chosen gains are then copied into the
benchmark file by hand, or not (IKC and NSA keep the system's default benchmark's gains);
tuning.md says which (`--render` rewrites it from tuning.json).
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from dataclasses import replace
from pathlib import Path

from nsa.benchmark import Benchmark, benchmark_path, default_benchmark, load_benchmark
from nsa.benchmark.grid import Axis, Grid
from nsa.run.metrics import summarize
from nsa.run.sweep import run_block
from nsa.systems import get_system

# Per system and controller type, gain -> values; the candidates are their product. One rule
# for all: the speed gains at x0.5, x1 and x2 of the starting gains (for NSA, kK at x1 and
# x2 where it was swept), a few more values for a law with a single gain, at most six
# candidates per controller (twelve for the tailed robot's NSA, whose orientation of t is
# tuned too). The starting gains: the system's default benchmark for IKC
# and NSA, the published or default values for the baselines (docs/baselines.md).
CANDIDATES = {
    "unicycle": {
        "ikc": {"kK": [0.175, 0.35, 0.7]},
        "nsa": {"kK": [0.35, 0.7], "kN": [1.05, 2.1, 4.2]},
        "aicardi": {"k_v": [0.5, 1.0], "h": [1.0, 2.0, 4.0]},
        "astolfi": {
            "k_rho": [0.5, 1.0],
            ("k_alpha", "k_beta"): [(2.0, -0.5), (4.0, -1.0), (8.0, -2.0)],
        },
    },
    "tailed_robot": {  # flight.toml: kK = 8, kN = 24
        "ikc": {"kK": [4.0, 8.0, 16.0]},
        # and the range slide off and on (0.1: rad/s per unit barrier slope, of the order
        # of the tail's speed limit where the barrier's slope is ~100, 4 deg from a stop)
        # and t oriented both ways (docs/method.md, "The orientation of t"): each
        # benchmark's own starts decide it
        "nsa": {
            "kN": [24.0, 48.0, 96.0],
            "range_gain": [0.0, 0.1],
            "orientation": ["away", "towards"],
        },
        "nsa_qp": {
            "kN": [24.0, 48.0, 96.0],
            "range_gain": [0.0, 0.1],
            "orientation": ["away", "towards"],
        },
        # k J^T e against IKC's kK J^+ e: J's singular values are 0.5 to 0.9 here, so k of
        # kK / sigma^2 = 10 to 32 matches IKC's speed; x0.5 .. x4 around kK
        "jacobian_transpose": {"k": [4.0, 8.0, 16.0, 32.0]},
    },
    "underwater_vehicle": {  # current.toml: kK = 0.2, kN = 1.2
        "ikc": {"kK": [0.1, 0.2, 0.4]},
        "nsa": {"kN": [0.6, 1.2, 2.4]},
        # Aicardi's k_v is IKC's kK (v = k_v rho near alpha = 0): x0.5 .. x2 of 0.2
        "aicardi": {"k_v": [0.1, 0.2, 0.4], "h": [1.0, 4.0]},
    },
    "underwater_heave": {  # default.toml: kK = 0.2, kN = 1.2, as the vehicle's
        "ikc": {"kK": [0.1, 0.2, 0.4]},
        "nsa": {"kN": [0.6, 1.2, 2.4]},
    },
    "floating_arm": {  # default.toml: kK = 0.1, kN = 0.2
        "ikc": {"kK": [0.05, 0.1, 0.2]},
        "nsa": {"kN": [0.1, 0.2, 0.4]},
        "nsa_qp": {"kN": [0.1, 0.2, 0.4]},
    },
}


def candidates(system: str, kind: str, base: dict) -> list[dict]:
    """The gains to try: the product of the listed values over `base`; `base` alone for a
    controller without gains to tune (the passive tail)."""
    grid = CANDIDATES[system].get(kind, {})
    out = []
    for values in itertools.product(*grid.values()):
        gains = dict(base)
        for key, value in zip(grid, values):
            gains.update(zip(key, value) if isinstance(key, tuple) else {key: value})
        out.append(gains)
    return out


def midpoint_grid(components: dict, keep: list[str]) -> Grid:
    """The lattice of midpoints between the reported lattice's points on every swept axis
    (num - 1 per axis), except the `keep` axes, which keep their reported values: no
    tuning start is a reported start, and a condition the benchmark sweeps on purpose (a
    current along or across the target heading) is kept as reported."""
    out = {}
    for name, v in components.items():
        if isinstance(v, Axis) and v.num > 1 and name not in keep:
            half = (v.max - v.min) / (v.num - 1) / 2
            v = Axis(v.min + half, v.max - half, v.num - 1)
        out[name] = v
    return Grid(out)


def _fmt_gains(gains: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in gains.items()) or "(no gains)"


def adoption(label: str, entry: dict, adopted: dict, default: Benchmark) -> str:
    """One line: whether the benchmark file's gains for `label` are the tuning's pick, and
    if not, which gains it has and why (those of the system's default benchmark: IKC and
    NSA are compared at their published gains)."""
    chosen = entry["chosen"]["gains"]
    if label not in adopted:
        return f"- {label}: not in the benchmark file; the tuning's pick is {_fmt_gains(chosen)}."
    have = adopted[label].gains
    if have == chosen:
        return f"- {label}: the tuning's pick ({_fmt_gains(chosen)}) is the benchmark file's."
    kind = entry["type"]
    published = [
        lab
        for lab, entry in default.controllers.items()
        if entry.kind(lab) == kind and entry.gains == have
    ]
    why = (
        f"the gains of the system's default benchmark ({default.name}.toml, [controllers."
        f"{published[0]}]), kept so that the baselines table compares against the published "
        "benchmark"
        if published
        else "gains set by hand in the benchmark file (see its comments)"
    )
    return (
        f"- {label}: NOT adopted. The tuning would pick {_fmt_gains(chosen)}; the benchmark "
        f"file has {_fmt_gains(have)}: {why}."
    )


def markdown(report: dict, adopted: dict, default: Benchmark) -> str:
    """tuning.md from a tuning.json `report` and the benchmark file's controllers
    `adopted` (label -> ControllerEntry): the candidates' table, the tuning's pick of each
    controller in bold, and which picks the benchmark file adopted."""
    system, benchmark = report["system"], report["benchmark"]
    cmd = f"python scripts/tune.py --system {system} --benchmark {benchmark}"
    if report.get("starts", "random") == "random":
        cmd += f" --samples {report['samples']} --seed {report['seed']}"
        starts = (
            f"the same {report['samples']} random starts (seed {report['seed']}) in the grid's box"
        )
    else:
        cmd += f" --starts midpoints --keep {','.join(report['keep'])}"
        n = report.get("n_starts") or next(iter(report["controllers"].values()))["chosen"]["n"]
        starts = (
            f"the same {n} starts, the midpoints between the reported lattice's points "
            f"(the axes {', '.join(report['keep']) or 'none'} kept as reported)"
        )
    only = report.get("only_rerun")
    measure = next(iter(report["tolerance"]))  # Delta of the first measure
    lines = [
        f"# Tuning: {system} / {benchmark}",
        "",
        f"`{cmd}`: every controller's candidates on {starts}, disjoint from the reported "
        f"lattice; horizon {report['horizon']} s, tolerances {report['tolerance']}. "
        f"Objective: {report['objective']}. **Bold**: the tuning's pick for each "
        f"controller. Whether benchmarks/{system}/{benchmark}.toml adopted it is stated below "
        "the table."
        + (
            f" Rows of {', '.join(only)} from a rerun with `--only {','.join(only)}`."
            if only
            else ""
        ),
        "",
        f"| controller | gains | converged | t50 [s] | t90 [s] | {measure} Delta p50 |",
        "|---|---|---|---|---|---|",
    ]
    fmt = lambda v, spec=".2f": "-" if v is None else format(v, spec)  # noqa: E731
    for label, entry in report["controllers"].items():
        for row in entry["candidates"]:
            mark = "**" if row == entry["chosen"] else ""
            lines.append(
                f"| {label} | {mark}{_fmt_gains(row['gains'])}{mark} | "
                f"{row['converged']}/{row['n']} | {fmt(row['t50'])} | {fmt(row['t90'])} | "
                f"{fmt(row.get('delta50'), '.3g')} |"
            )
    lines += ["", f"Gains in benchmarks/{system}/{benchmark}.toml:", ""]
    lines += [
        adoption(label, entry, adopted, default) for label, entry in report["controllers"].items()
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--system", default="unicycle")
    p.add_argument("--benchmark", default="baselines")
    p.add_argument("--samples", type=int, default=32)
    p.add_argument("--seed", type=int, default=101)
    p.add_argument(
        "--starts",
        choices=("random", "midpoints"),
        default="random",
        help="random: --samples uniform draws in the grid's box (seed --seed); midpoints: "
        "the lattice of midpoints between the reported lattice's points",
    )
    p.add_argument("--keep", default="", help="midpoints: comma-separated axes kept as reported")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=Path("results"))
    p.add_argument(
        "--only",
        help="comma-separated labels to (re)tune; the others' entries "
        "are kept from the existing tuning.json",
    )
    p.add_argument(
        "--render",
        action="store_true",
        help="only rewrite tuning.md from the committed tuning.json and benchmark files",
    )
    args = p.parse_args()
    cls = get_system(args.system)
    benchmark = load_benchmark(benchmark_path(cls, args.benchmark))
    out = args.out / cls.name / benchmark.name
    if args.render:
        report = json.loads((out / "tuning.json").read_text())
        (out / "tuning.md").write_text(
            markdown(report, benchmark.controllers, default_benchmark(cls))
        )
        print(f"wrote {out / 'tuning.md'}")
        return
    keep = [k for k in args.keep.split(",") if k]
    if args.starts == "midpoints":
        grid = midpoint_grid(benchmark.grid.components, keep)
    else:
        grid = Grid(benchmark.grid.components, args.samples, args.seed)
    system = benchmark.make_system(cls)
    measures = [m.name for m in system.measures]
    report = {
        "system": cls.name,
        "benchmark": benchmark.name,
        "starts": args.starts,
        "samples": args.samples if args.starts == "random" else None,
        "seed": args.seed if args.starts == "random" else None,
        "keep": keep,
        "horizon": benchmark.horizon,
        "tolerance": benchmark.tolerance,
        "objective": "max converged starts; within one start of the best, min median "
        "time to converge, then min median Delta (where no start can converge, as in a "
        "current across the heading, Delta alone decides)",
        "controllers": {},
    }
    only = args.only.split(",") if args.only else None
    if only:
        report["controllers"] = json.loads((out / "tuning.json").read_text())["controllers"]
        report["only_rerun"] = only
    for label, entry in benchmark.controllers.items():
        if only and label not in only:
            continue
        kind = entry.kind(label)
        rows = []
        for i, gains in enumerate(candidates(cls.name, kind, entry.gains)):
            t0 = time.perf_counter()
            b = replace(benchmark, grid=grid, controllers={label: replace(entry, gains=gains)})
            r = run_block(cls.name, b.to_json(), label, threads=args.threads)
            s = summarize(r.records, measures)
            rows.append(
                {
                    "gains": gains,
                    "converged": s["converged"],
                    "n": s["n"],
                    "t50": s["time_to_converge"]["median"],
                    "t90": s["time_to_converge"]["p90"],
                    "delta50": s["neighbourhood"][measures[0]]["p50"],
                    "diverged": s["diverged"],
                    "wall_s": round(time.perf_counter() - t0, 1),
                }
            )
            print(f"{label} #{i} {rows[-1]} ({time.perf_counter() - t0:.0f} s)", flush=True)
        best_n = max(row["converged"] for row in rows)
        near = [row for row in rows if row["converged"] >= best_n - 1]
        chosen = min(
            near,
            key=lambda row: (
                row["t50"] is None,
                row["t50"] or 0.0,
                row["delta50"] if row["delta50"] is not None else float("inf"),
            ),
        )
        report["controllers"][label] = {"type": kind, "candidates": rows, "chosen": chosen}
    report["n_starts"] = len(grid.points(system.initial_names))
    out.mkdir(parents=True, exist_ok=True)
    (out / "tuning.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "tuning.md").write_text(markdown(report, benchmark.controllers, default_benchmark(cls)))
    print(f"wrote {out / 'tuning.json'} and {out / 'tuning.md'}")


if __name__ == "__main__":
    main()
