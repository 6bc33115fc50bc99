"""NSA over the whole state space for targets anywhere in the box, not one target.

    python scripts/target_study.py [--targets 6] [--starts 500] [--seed 0] [--out results/unicycle]

Draws --targets targets uniformly over [-3, 3]^2 m and all headings, and for each runs the
`full_state` benchmark's controllers from --starts random starts over the same box and all
headings (40 s, 1 cm and 1 deg held to the end), through `nsa.run.sweep.sweep`. Writes
target_study.json and target_study.md: the convergence rate per target and controller.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.benchmark.grid import Axis, Grid
from nsa.run.sweep import sweep
from nsa.systems import get_system


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--targets", type=int, default=6)
    p.add_argument("--starts", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("results/unicycle"))
    args = p.parse_args(argv)
    cls = get_system("unicycle")
    spec = benchmark_path(cls, "full_state")
    base = load_benchmark(spec)
    system = base.make_system(cls)
    rng = np.random.default_rng(args.seed)
    rows = []
    for i in range(args.targets):
        target = {
            "x": float(rng.uniform(-3, 3)),
            "y": float(rng.uniform(-3, 3)),
            "heading": float(rng.uniform(-180, 180)),
        }
        # random starts over the box and the whole circle of headings (-180 = 180 is no
        # duplicate for random draws)
        starts = Grid(
            dict(base.grid.components, heading=Axis(-180.0, 180.0, 2)),
            samples=args.starts,
            seed=args.seed + 1 + i,
        )
        benchmark = replace(base, target=target, grid=starts)
        benchmark.check(system)
        summary, _, _ = sweep(system, benchmark, benchmark_file=spec, progress=False)
        for label, s in summary["controllers"].items():
            rows.append(
                {
                    "target": target,
                    "controller": label,
                    "converged": s["converged"],
                    "n": s["n"],
                    "converged_fraction": s["converged_fraction"],
                    "time_to_converge": s["time_to_converge"],
                }
            )
            print(f"target {i}: {target} {label} {s['converged_fraction']:.2%}", flush=True)
    me = " ".join(["python scripts/target_study.py", *(sys.argv[1:] if argv is None else argv)])
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "target_study.json").write_text(
        json.dumps({"command": me, "benchmark": base.to_json(), "rows": rows}, indent=2) + "\n"
    )
    lines = [
        f"# NSA for targets anywhere in [-3, 3]^2 m x all headings ({args.starts} random "
        "starts each)",
        "",
        f"Made by `{me}` from the `full_state` benchmark (40 s; 1 cm and 1 deg held to the end).",
        "",
        "| target (x [m], y [m], heading [deg]) | controller | converged | t50 / t90 [s] |",
        "|---|---|---|---|",
    ]
    for r in rows:
        t, tc = r["target"], r["time_to_converge"]
        times = "-" if tc["median"] is None else f"{tc['median']:.3g} / {tc['p90']:.3g}"
        lines.append(
            f"| ({t['x']:.2f}, {t['y']:.2f}, {t['heading']:.1f}) | {r['controller']} "
            f"| {r['converged_fraction']:.2%} ({r['converged']}/{r['n']}) | {times} |"
        )
    for label in dict.fromkeys(r["controller"] for r in rows):
        mine = [r for r in rows if r["controller"] == label]
        total, n = sum(r["converged"] for r in mine), sum(r["n"] for r in mine)
        worst = min(r["converged_fraction"] for r in mine)
        lines.append(
            f"\n- {label}: {total}/{n} ({total / n:.2%}) in all; worst target {worst:.2%}."
        )
    (args.out / "target_study.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
