"""CI regression: each controller's convergence rate on a reduced grid, against the
committed baseline in results/SYSTEM/ci/ (made by the command in its summary.json)."""

from pathlib import Path

import pytest

from nsa import results
from nsa.bench import sweep
from nsa.spec import default_benchmark_path, load_benchmark
from nsa.systems import get_system

RESULTS = Path(__file__).resolve().parents[1] / "results"
CI_GRID_SIZE = {"unicycle": 5}  # points per swept axis: 25 initial states
# One grid point of 25 is 0.04: a rate may move by less than that (floating-point noise
# across machines), not by a whole point.
TOLERANCE = 0.035


@pytest.mark.parametrize("name", sorted(CI_GRID_SIZE))
def test_convergence_rates_match_baseline(name):
    folder = RESULTS / name / "ci"
    baseline = results.read_summary(folder)
    bench = load_benchmark(default_benchmark_path(name)).with_overrides(size=CI_GRID_SIZE[name])
    assert bench.to_json() == baseline["benchmark"], (
        f"results/{name}/ci is stale for benchmarks/{name}.toml: regenerate it with "
        f"`python -m nsa.bench {name} --grid --size {CI_GRID_SIZE[name]} --out {folder.relative_to(RESULTS.parent)}`"
    )
    system = get_system(name)()
    bench.check(system)
    summary, _, _ = sweep(system, bench, progress=False)
    moved = []
    for controller, base in baseline["controllers"].items():
        now = summary["controllers"][controller]["converged_fraction"]
        if abs(now - base["converged_fraction"]) > TOLERANCE:
            moved.append(f"{controller}: {base['converged_fraction']:.3f} -> {now:.3f} "
                         f"({now - base['converged_fraction']:+.3f})")
    assert not moved, f"{name}: convergence rate moved beyond {TOLERANCE}: " + "; ".join(moved)
