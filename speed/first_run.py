"""The first run after an install, and the second: what compiling costs once.

    python speed/first_run.py [--system unicycle ... | --system all] [--horizon 0.1]
                              [--json FILE]

Per system, a fresh copy of this package (its `nsa/` folder with the models and benchmark
files in `nsa/data/`, as a wheel lays them out: no compiled code cached beside it) runs
`python -m nsa.bench SYSTEM --grid --horizon H --threads 1 --quiet` twice, by the same
interpreter. Prints each run's wall time and the compile time the run itself reports on
stderr ("nsa: compiled in X s", nsa.core.compiled), none where it loaded everything from the
cache. Each system starts from its own fresh copy, so each first run compiles all it needs,
as a user's first run would. The short horizon keeps the physics out of the times; what is
left is the process's start, compiling or loading the kernels, and writing the results and
figures.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from bench_job import SYSTEMS

HERE = Path(__file__).resolve().parents[1]
COMPILED = re.compile(r"nsa: compiled in ([0-9.]+) s")


def fresh_copy(into: Path) -> Path:
    """This package copied into `into` as its wheel installs it (the folders pyproject's
    force-include puts inside it: the models and benchmark files in nsa/data/), without
    any cached compiled code."""
    shutil.copytree(HERE / "nsa", into / "nsa", ignore=shutil.ignore_patterns("__pycache__"))
    wheel = tomllib.loads((HERE / "pyproject.toml").read_text())["tool"]["hatch"]["build"]
    for source, target in wheel["targets"]["wheel"]["force-include"].items():
        shutil.copytree(HERE / source, into / target)
    return into


def run(tree: Path, system: str, horizon: float) -> dict:
    """One `python -m nsa.bench` process on the source tree: its wall seconds and the
    seconds it says it compiled (None: nothing compiled)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "nsa.bench", system, "--grid", "--horizon", str(horizon)]
        cmd += ["--threads", "1", "--quiet", "--out", out]
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=out)
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {proc.stderr.strip()[-500:]}")
    found = COMPILED.search(proc.stderr)
    return {"wall_s": wall, "compiled_s": float(found.group(1)) if found else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--system", action="append", choices=(*SYSTEMS, "all"))
    ap.add_argument("--horizon", type=float, default=0.1)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    systems = SYSTEMS if not args.system or "all" in args.system else args.system
    report = {"horizon": args.horizon, "systems": {}}
    for system in systems:
        with tempfile.TemporaryDirectory() as tmp:
            tree = fresh_copy(Path(tmp))
            first, second = run(tree, system, args.horizon), run(tree, system, args.horizon)
        report["systems"][system] = {"first": first, "second": second}
        said = [
            "nothing compiled" if r["compiled_s"] is None else f"compiled {r['compiled_s']:.1f} s"
            for r in (first, second)
        ]
        print(
            f"{system:20s} first run {first['wall_s']:6.1f} s ({said[0]}), "
            f"second {second['wall_s']:5.1f} s ({said[1]})",
            flush=True,
        )
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
