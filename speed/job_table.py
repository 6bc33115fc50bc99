"""The main job's table of docs/scaling.md, rendered from speed/bench_job.py's JSON.

    python speed/job_table.py results/speed/job_*.json

One Markdown row per system and source tree (the trees in the order they were given to
bench_job): the job, its starts and steps, and the medians (min-max) of the per-round
ratios: whole process / replay and rollout() / replay on one thread, and the whole process
on one thread over two.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HEADER = (
    "| system (benchmark, starts x steps) | commit | whole / replay, 1 thr | "
    "rollout / replay, 1 thr | whole 1 thr / 2 thr | whole, 1 thr |\n|---|---|---|---|---|---|"
)


def _ratio(r: dict) -> str:
    return f"{r['median']:.2f} ({r['min']:.2f}-{r['max']:.2f})"


def rows(report: dict) -> list[str]:
    out = []
    for system, job in report["systems"].items():
        for tree, row in job["trees"].items():
            setup, ratios = row["setup"], row["ratios"]
            two = ratios.get("job_1_over_2")
            out.append(
                f"| {system} ({setup['benchmark']}, {setup['points']} x {setup['steps']}) "
                f"| {(report['commits'].get(tree) or tree)[:7]} "
                f"| {_ratio(ratios['job_over_replay_1'])} "
                f"| {_ratio(ratios['rollout_over_replay_1'])} "
                f"| {_ratio(two) if two else '-'} "
                f"| {row['times']['job_wall_1']['median']:.2f} s |"
            )
    return out


def main() -> None:
    print(HEADER)
    for path in sys.argv[1:]:
        print("\n".join(rows(json.loads(Path(path).read_text()))))


if __name__ == "__main__":
    main()
