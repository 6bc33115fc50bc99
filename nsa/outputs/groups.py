"""Results grouped by a swept name: the convergence rate per value of one grid axis (a
component of the initial state, or a `[model.NAME]` parameter), or of one controller gain
that a gain sweep expanded into labelled settings. `python -m nsa.report DIR --by NAME`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nsa.benchmark import benchmark_from_dict
from nsa.core.errors import UsageError
from nsa.run import results
from nsa.systems import get_system


def swept_names(summary: dict) -> list[str]:
    """What a sweep's results can group by: swept grid axes, then swept gains."""
    comps = summary["benchmark"]["grid"]["components"]
    names = [k for k, v in comps.items() if isinstance(v, dict)]
    for s in summary["controllers"].values():
        names += [k for k in s.get("sweep", {}) if k != "of" and k not in names]
    return names


def convergence_by(out: Path, summary: dict, name: str) -> dict[str, tuple]:
    """{line label: (values, convergence rates, points per value)}: one line per
    controller for a grid axis, one per swept controller for a gain."""
    if name not in swept_names(summary):
        raise UsageError(
            f"--by {name}: not swept here; swept: {', '.join(swept_names(summary)) or 'nothing'}"
        )
    comps = summary["benchmark"]["grid"]["components"]
    if name in comps:
        if summary["benchmark"]["grid"]["samples"] is not None:
            raise UsageError(f"--by {name}: random samples have no values to group by")
        benchmark = benchmark_from_dict(summary["benchmark"], "summary.json")
        system = get_system(summary["system_ref"])()
        names = benchmark.grid_names(system)
        column = benchmark.grid.points(names)[:, names.index(name)]
        points = results.read_points(out)["controllers"]
        lines = {}
        for label in summary["controllers"]:
            converged = points[label]["converged"].astype(bool)
            values = np.unique(column)
            rates = np.array([converged[column == v].mean() for v in values])
            counts = np.array([(column == v).sum() for v in values])
            lines[label] = (values, rates, counts, _delta(points[label], column, values))
        return lines
    grouped: dict[str, list] = {}
    for s in summary["controllers"].values():
        sweep = s.get("sweep", {})
        if name in sweep:
            grouped.setdefault(sweep["of"], []).append(
                (sweep[name], s["converged_fraction"], s["n"])
            )
    return {
        of: (*(np.array(col) for col in zip(*sorted(rows))), None) for of, rows in grouped.items()
    }


def _delta(records: dict, column: np.ndarray, values: np.ndarray) -> np.ndarray | None:
    """Median Delta of the first measure per value, where the run recorded Delta."""
    if "neighbourhood" not in records:
        return None
    delta = np.asarray(records["neighbourhood"], dtype=float)[:, 0]
    return np.array([np.nanmedian(delta[column == v]) for v in values])


def table(name: str, lines: dict[str, tuple]) -> str:
    """The rates (and median Delta of the first measure, where recorded) as Markdown: a
    row per value, a column per line."""
    values = np.unique(np.concatenate([line[0] for line in lines.values()]))
    out = [f"| {name} | " + " | ".join(lines) + " |", "|---|" + "---|" * len(lines)]
    for v in values:
        cells = []
        for vals, rates, counts, delta in lines.values():
            hit = np.flatnonzero(vals == v)
            if not hit.size:
                cells.append("-")
                continue
            i = hit[0]
            cell = f"{100 * rates[i]:.1f}% of {counts[i]}"
            cells.append(cell if delta is None else f"{cell}, Delta p50 {delta[i]:.3g}")
        out.append(f"| {v:g} | " + " | ".join(cells) + " |")
    return "\n".join(out)
