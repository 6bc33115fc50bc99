"""The closed loop's speed table of docs/scaling.md, rendered from bench_rollout's JSON.

    python speed/table.py [results/speed/rollout_*.json ...]

Each file is the final line of one `python speed/bench_rollout.py ... --json PATH` run.
Prints one Markdown row per file: microseconds per simulated step per start (medians) of
bare Batch stepping, of the per-step Batch (the closed loop's floor), of the closed loop
and of its time inside Batch.step, the ratios at equal threads (medians of the
per-round ratios, min-max), and on 2 threads the ratios in lanes and in one Batch, the
default's pick (default_lanes) marked.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parents[1] / "results" / "speed"
HEADER = (
    "| system (controller, horizon) | bare Batch 1 / 2 thr | per-step floor 1 thr | "
    "closed loop 1 / 2 thr | of which in Batch.step, 1 thr | ratio 1 thr | floor ratio "
    "1 thr | ratio 2 thr | speed-up from 2 threads | 2 thr: lanes / one Batch |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def _ratio(r: dict) -> str:
    return f"{r['median']:.2f} ({r['min']:.2f}-{r['max']:.2f})"


def row(run: dict) -> str:
    us, ratios = run["us_per_step"], run["ratios"]
    floor = us["batch_per_step_1"]["median"] / us["bare_batch_1"]["median"]
    lanes, one = (
        ratios[k]["median"] for k in ("lanes_over_bare_batch_all", "one_batch_over_bare_batch_all")
    )
    ways = (
        f"**{lanes:.2f}** / {one:.2f}"
        if run["default_lanes"] > 1
        else f"{lanes:.2f} / **{one:.2f}**"
    )
    return (
        f"| {run['system']} ({run['controller']}, {run['horizon']:g} s) "
        f"| {us['bare_batch_1']['median']:.2f} / {us['bare_batch_all']['median']:.2f} "
        f"| {us['batch_per_step_1']['median']:.2f} "
        f"| {us['closed_loop_1']['median']:.2f} / {us['closed_loop_all']['median']:.2f} "
        f"| {us['closed_loop_physics_1']['median']:.2f} "
        f"| {_ratio(ratios['closed_loop_over_bare_batch_1'])} "
        f"| {floor:.2f} "
        f"| {_ratio(ratios['closed_loop_over_bare_batch_all'])} "
        f"| {_ratio(ratios['threads_speedup_closed_loop'])} "
        f"| {ways} |"
    )


def main() -> None:
    paths = [Path(p) for p in sys.argv[1:]] or sorted(RESULTS.glob("rollout_*.json"))
    if not paths:
        raise SystemExit(f"no bench_rollout JSON given, and none in {RESULTS}")
    print(HEADER)
    for path in paths:
        print(row(json.loads(path.read_text())))


if __name__ == "__main__":
    main()
