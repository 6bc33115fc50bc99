"""The unicycle under realistic sensing: control rate x measurement delay x sensor noise.

    python scripts/robustness.py [--benchmark paper] [--size 9] [--out results/unicycle]

Runs every controller of the benchmark over its grid (at --size points per swept axis) for
each combination of control rate (500, 100, 50 Hz), delay (0, 10, 20 ms) and noise (none;
1 mm on x and y with 0.1 deg on the heading), through `nsa.run.sweep.sweep`, as `nsa.bench
--control-period --delay --noise` would. Convergence is judged on the true state. Writes
robustness.json (every summary) and robustness.md (the table) to --out.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.benchmark.sensing import Sensing
from nsa.report import fmt
from nsa.run.sweep import sweep
from nsa.systems import get_system

RATES = (500.0, 100.0, 50.0)  # Hz
DELAYS = (0.0, 0.010, 0.020)  # s
NOISES = ({}, {"x": 0.001, "y": 0.001, "heading": 0.1})  # std, file units (m, deg)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--benchmark", default="paper")
    p.add_argument("--size", type=int, default=9, help="points per swept axis")
    p.add_argument("--out", type=Path, default=Path("results/unicycle"))
    args = p.parse_args(argv)
    cls = get_system("unicycle")
    spec = benchmark_path(cls, args.benchmark)
    base = load_benchmark(spec).with_overrides(size=args.size)
    system = base.make_system(cls)  # sensing, all that varies below, is not the system's
    rows = []
    for rate, delay, noise in itertools.product(RATES, DELAYS, NOISES):
        sensing = Sensing(control_period=1.0 / rate, delay=delay, noise=noise, seed=0)
        benchmark = base.with_overrides(sensing=sensing)
        benchmark.check(system)
        summary, _, _ = sweep(system, benchmark, benchmark_file=spec, progress=False)
        for label, s in summary["controllers"].items():
            rows.append(
                {
                    "rate_hz": rate,
                    "delay_s": delay,
                    "noise": noise,
                    "controller": label,
                    "summary": s,
                }
            )
            print(
                f"{rate:5.0f} Hz {1e3 * delay:4.0f} ms noise={bool(noise)!s:5} {label:4} "
                f"{s['converged_fraction']:6.1%}",
                flush=True,
            )

    args.out.mkdir(parents=True, exist_ok=True)
    me = " ".join(["python scripts/robustness.py", *(sys.argv[1:] if argv is None else argv)])
    data = {"command": me, "benchmark": base.to_json(), "rows": rows}
    (args.out / "robustness.json").write_text(json.dumps(data, indent=2) + "\n")
    n = rows[0]["summary"]["n"]
    lines = [
        f"# Unicycle robustness: control rate, delay and noise ({n} starts each)",
        "",
        f"Made by `{me}` on the `{args.benchmark}` benchmark at {args.size} points per "
        "axis; convergence (position < 1 cm and heading < 1 deg, held to the end) is "
        "judged on the true state. Noise: 1 mm on x and y, 0.1 deg on the heading, "
        "seeded. See docs/method.md for what the numbers mean.",
        "",
        "| control rate [Hz] | delay [ms] | noise | controller | converged | t50 [s] | "
        "position error p50 / p90 / max [mm] | heading error p50 / p90 / max [deg] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["summary"]
        pos, head = s["final_error"]["position"], s["final_error"]["heading"]
        mm = [None if pos[q] is None else 1e3 * pos[q] for q in ("p50", "p90", "max")]
        lines.append(
            f"| {r['rate_hz']:.0f} | {1e3 * r['delay_s']:.0f} | "
            f"{'1 mm, 0.1 deg' if r['noise'] else 'none'} | {r['controller']} | "
            f"{s['converged_fraction']:.1%} | {fmt(s['time_to_converge']['median'])} | "
            + " / ".join(fmt(v) for v in mm)
            + " | "
            + " / ".join(fmt(head[q]) for q in ("p50", "p90", "max"))
            + " |"
        )
    (args.out / "robustness.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
