"""Results grouped by swept names: the convergence rate per value of one grid axis (a
component of the initial state, or a `[model.NAME]` parameter), or of one controller gain
that a gain sweep expanded into labelled settings (`python -m nsa.report DIR --by NAME`);
or per pair of values of two grid axes (`--by A,B`).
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
    if name in summary["benchmark"]["grid"]["components"]:
        (column,) = _grid_columns(summary, [name])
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


def convergence_by_pair(out: Path, summary: dict, names: list[str]) -> dict[str, tuple]:
    """{controller label: (values of the first axis, of the second, convergence rates
    (V1, V2), points per pair (V1, V2))} for two swept grid axes `names`."""
    comps = summary["benchmark"]["grid"]["components"]
    given = ",".join(names)
    axes = [k for k, v in comps.items() if isinstance(v, dict)]
    if len(names) != 2 or names[0] == names[1] or not set(names) <= set(axes):
        raise UsageError(
            f"--by {given}: two different swept grid axes; swept here: {', '.join(axes) or 'none'}"
        )
    first, second = _grid_columns(summary, names)
    v1, v2 = np.unique(first), np.unique(second)
    cell = (first[:, None] == v1)[:, :, None] & (second[:, None] == v2)[:, None, :]  # (N, V1, V2)
    counts = cell.sum(axis=0)
    lines = {}
    for label, records in results.read_points(out)["controllers"].items():
        converged = np.asarray(records["converged"], dtype=bool)
        hits = (cell & converged[:, None, None]).sum(axis=0)
        lines[label] = (v1, v2, hits / np.maximum(counts, 1), counts)
    return lines


def _grid_columns(summary: dict, names: list[str]) -> list[np.ndarray]:
    """Each grid axis's value at every point of the sweep, in the order of its records."""
    if summary["benchmark"]["grid"]["samples"] is not None:
        raise UsageError(f"--by {','.join(names)}: random samples have no values to group by")
    benchmark = benchmark_from_dict(summary["benchmark"], "summary.json")
    system = get_system(summary["system_ref"])()
    grid_names = benchmark.grid_names(system)
    points = benchmark.grid.points(grid_names)
    return [points[:, grid_names.index(name)] for name in names]


def pair_table(names: list[str], lines: dict[str, tuple]) -> str:
    """The rates per pair of values as Markdown: per controller, a row per value of the
    first axis and a column per value of the second."""
    a, b = names
    out = []
    for label, (v1, v2, rates, counts) in lines.items():
        out += [f"**{label}** (rows: {a}; columns: {b})", ""]
        out += ["| " + " | ".join([f"{a} \\ {b}", *(f"{v:g}" for v in v2)]) + " |"]
        out += ["|---|" + "---|" * len(v2)]
        for i, v in enumerate(v1):
            cells = [f"{100 * rates[i, j]:.1f}% of {counts[i, j]}" for j in range(len(v2))]
            out.append(f"| {v:g} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out).rstrip("\n")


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
