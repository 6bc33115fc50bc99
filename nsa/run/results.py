"""A sweep's results as data: summary.json, points.json and trajectories.npz in one folder.

Markdown and figures are rendered from these files, never the other way round.
"""

from __future__ import annotations

import json
import os
import shlex
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from nsa.core.errors import OutputError

if TYPE_CHECKING:  # for the annotation only: writing results needs no MuJoCo
    from nsa.run.rollout import Rollout


def check_writable(out: Path) -> None:
    """Fail now, not after the sweep, if `out` cannot take the results."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".nsa-write-probe"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise OutputError(f"output directory {out} is not writable: {err.strerror}") from None


def _jsonable(a: np.ndarray) -> list:
    """Arrays to lists with NaN as null, so that the JSON is standard."""
    a = np.asarray(a)
    if a.dtype == bool or a.dtype.kind in "US":
        return a.tolist()
    return np.where(np.isfinite(a), a, None).tolist()


def write_atomic(path: Path, text: str) -> None:
    """Write, then rename: a reader never sees half a file, even after a crash."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write(out: Path, summary: dict, initial: np.ndarray, rollouts: dict[str, Rollout]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    # allow_nan=False: NaN is not JSON; what may be missing is null (see _jsonable).
    write_atomic(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    points = {
        "initial": _jsonable(initial),
        "controllers": {
            name: {key: _jsonable(value) for key, value in r.records.items()}
            for name, r in rollouts.items()
        },
    }
    write_atomic(out / "points.json", json.dumps(points, allow_nan=False) + "\n")
    np.savez_compressed(
        out / "trajectories.npz",
        times=next(iter(rollouts.values())).times,
        **{name: r.trajectory for name, r in rollouts.items()},
    )


def read_summary(out: Path) -> dict:
    return json.loads((Path(out) / "summary.json").read_text())


def read_points(out: Path) -> dict:
    """points.json with its lists back as arrays (null as NaN)."""
    data = json.loads((Path(out) / "points.json").read_text())

    def arr(v):
        a = np.array(v)
        keep = a.dtype == bool or a.dtype.kind == "U"
        return a if keep else np.array(v, dtype=float)  # None -> NaN

    return {
        "initial": np.array(data["initial"], dtype=float),
        "controllers": {
            c: {k: arr(v) for k, v in rec.items()} for c, rec in data["controllers"].items()
        },
    }


def read_trajectories(out: Path) -> dict[str, np.ndarray]:
    with np.load(Path(out) / "trajectories.npz") as f:
        return {k: f[k] for k in f.files}


def command_line(argv: list[str], module: str = "nsa.bench") -> str:
    """The command that made a run, as a user would type it again: `python -m module`
    with the arguments `argv` (the program's own name not among them)."""
    return " ".join([f"python -m {module}", *(shlex.quote(a) for a in argv)])
