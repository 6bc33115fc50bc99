"""A benchmark's reachability ceiling: the share of its starts that some input path brings to
the target by the benchmark's own rule, found offline by a planner with full knowledge
(nsa.reachability) and committed as data beside the benchmark file, which names it
(`ceiling = "flight.ceiling.json"`).

The file is keyed by the task it was planned for (`task_sha256`: everything of the
benchmark but its grid, controllers and labels, with the model and every file it includes),
so a changed horizon, tolerance, limit or model shows it stale. The grid is the file's own
list of starts: a sweep reads the ceiling for its starts, matched by value (a reduced grid
whose starts lie on the full one reads its part), and counts, on top of the planner's,
every start that one of its controllers reached where the planner did not: the ceiling
such a controller raises.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from nsa.core.errors import SpecError
from nsa.core.provenance import model_sha256

# The fields of a benchmark that decide which of its starts are reachable.
TASK_FIELDS = ("system", "horizon", "target", "tolerance", "sensing", "limits", "parameters")
TASK_FIELDS += ("model",)
MATCH = 1e-6  # a start of the sweep is the ceiling's within this, relative to the grid's scale


def task_sha256(system, benchmark) -> str:
    """The sha256 of what decides which starts are reachable: the benchmark's task, less
    its grid, and the model."""
    task = {k: v for k, v in benchmark.to_json().items() if k in TASK_FIELDS}
    task["model_sha256"] = None if system.source is None else model_sha256(system.source)
    return hashlib.sha256(json.dumps(task, sort_keys=True).encode()).hexdigest()


def command(system, benchmark) -> str:
    """The command that plans the ceiling of a built-in benchmark."""
    return f"python -m nsa.reachability {system.name} {benchmark.name} --study"


def read(path: Path) -> dict:
    """A ceiling file; SpecError (one line) if it is missing or not one."""
    try:
        data = json.loads(Path(path).read_text())
    except OSError as err:
        raise SpecError(f"cannot read ceiling file {path}: {err.strerror}") from None
    except json.JSONDecodeError as err:
        raise SpecError(f"{path}: not a ceiling file (JSON: {err})") from None
    missing = {"task_sha256", "planner", "starts", "reached"} - set(data)
    if missing:
        raise SpecError(f"{path}: not a ceiling file (no {', '.join(sorted(missing))})")
    return data


def for_sweep(
    system, benchmark, path: Path, starts: np.ndarray, converged: dict[str, np.ndarray]
) -> tuple[dict, np.ndarray]:
    """The ceiling over a sweep's `starts` (B, n + setup, file units), with the controllers'
    `converged` flags (B,) by label: what the summary's `ceiling` holds, and which starts
    it reaches (B,)."""
    data = read(path)
    planned = np.asarray(data["starts"], dtype=float)
    scale = np.maximum(np.ptp(planned, axis=0), 1.0)
    near = np.abs(starts[:, None, :] - planned[None]) <= MATCH * scale
    match = near.all(axis=-1)
    found = match.any(axis=1)
    planner = np.zeros(len(starts), dtype=bool)
    planner[found] = np.asarray(data["reached"], dtype=bool)[match[found].argmax(axis=1)]
    raised = {label: c & found & ~planner for label, c in converged.items()}
    reached = planner | np.logical_or.reduce(list(raised.values()), initial=False)
    n = int(found.sum())
    summary = {
        "file": Path(path).name,
        "current": data["task_sha256"] == task_sha256(system, benchmark),
        "planner": data["planner"],
        "n": n,
        "uncovered": int(len(starts) - n),  # starts the file has no plan for
        "planner_converged": int(planner.sum()),
        "converged": int(reached.sum()),
        "converged_fraction": reached.sum() / n if n else None,
        "raised_by": {label: int(r.sum()) for label, r in raised.items() if r.any()},
        "components": list(system.initial_names),
        "unreached": starts[found & ~reached].tolist(),
    }
    return summary, reached


def of_sweep(
    system, benchmark, benchmark_file: Path | None, converged: dict[str, np.ndarray]
) -> tuple[dict | None, np.ndarray | None]:
    """What a sweep's summary says of the ceiling its benchmark file names, with the
    controllers' `converged` flags (B,) by label, and which starts it reaches (B,) where
    the shares apply: None for a benchmark without one; a ceiling named and not planned
    yet is said (`missing`: the command that plans it), not fatal; one planned for
    another task or model gives no shares."""
    if benchmark.ceiling is None or benchmark_file is None:
        return None, None
    path = Path(benchmark_file).parent / benchmark.ceiling
    if not path.exists():
        return {"file": path.name, "missing": command(system, benchmark)}, None
    starts = system.to_display(benchmark.initial_states(system))
    summary, reached = for_sweep(system, benchmark, path, starts, converged)
    return summary, reached if summary["current"] else None


def share(converged: np.ndarray, reached: np.ndarray) -> float | None:
    """A controller's convergence as a share of the ceiling: of the starts it `reached`."""
    n = int(reached.sum())
    return float((converged & reached).sum() / n) if n else None
