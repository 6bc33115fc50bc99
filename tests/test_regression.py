"""CI regression: every benchmark with a ci_size runs on that reduced grid and must match its
committed baseline, results/SYSTEM/BENCHMARK/ci/ in the system's home (made by the command
in its summary.json, with the marginal check on: nsa.run.marginal).

The run starts from the grid moved by 1e-12 of its scale, so that its floating-point results
differ from the baseline's in the last bits, as another CPU's would (its libm and SIMD paths
round otherwise). Compared, per controller:
- point by point, the outcome (converged or not) of every point the baseline found robust:
  one changed point fails, whatever the grid's size; marginal points are not compared;
- over the points that converge robustly, the medians of time to converge and effort (to
  5%) and the mean saturation (to one percentage point). Not over the others: a run that
  does not settle (a tail chattering at its stop, clipped per actuator) spends an effort
  that a 1e-12 move changes by up to 15%, though its outcome holds;
- where a drift benchmark's points have a drift in the null space at the target (which no
  input cancels: no point of theirs converges), its headline: the median Delta of each
  group of equal such drift (nsa.run.metrics.by_null_drift), to 10%.
"""

from dataclasses import replace

import numpy as np
import pytest

from nsa.benchmark import Benchmark, benchmark_files, load_benchmark
from nsa.benchmark import ceiling as ceilings
from nsa.benchmark.grid import Axis
from nsa.run import results
from nsa.run.marginal import REFERENCE_DIRECTIONS, grid_scale
from nsa.run.metrics import drift_groups
from nsa.run.sweep import sweep
from nsa.systems import get_system, system_names

# Every benchmark with a ci_size has a CI baseline: System.results_dir() / BENCHMARK / "ci".
CI_BENCHMARKS = [
    (system, name)
    for system, cls in ((n, get_system(n)) for n in system_names())
    for name, path in benchmark_files(cls).items()
    if load_benchmark(path).ci_size is not None
]
SHIFT = 1e-12  # of the grid's scale: far below 1e-9, the marginal check's perturbation
# The medians move smoothly with the control law, so a small relative band catches a
# changed law (a sign-only gamma costs four times the effort and saturates six times as
# often) while leaving room for floating-point noise across machines.
MEDIAN_TOLERANCE = {"time_to_converge": 0.05, "effort": 0.05}  # relative
SATURATION_TOLERANCE = 0.01  # absolute: one percentage point of the steps
HEADLINE_TOLERANCE = 0.10  # relative, on a median Delta of a group of equal drift


def shifted(bench: Benchmark, names: tuple[str, ...], size: float) -> Benchmark:
    """`bench` with its grid's initial-state components `names` moved by `size` of the
    grid's scale (nsa.run.marginal.grid_scale): the same lattice, every start a hair away."""
    comps = dict(bench.grid.components)
    for name, scale in zip(names, grid_scale(bench.grid, names)):
        v, d = comps[name], size * scale
        comps[name] = Axis(v.min + d, v.max + d, v.num) if isinstance(v, Axis) else v + d
    return replace(bench, grid=replace(bench.grid, components=comps))


def _median(values: np.ndarray) -> float | None:
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else None


def compare(label: str, base: dict, now: dict) -> list[str]:
    """What moved between the baseline's per-point records `base` (points.json) and this
    run's `now` of one controller: robust outcomes point by point, then the medians and
    the saturation over the points that converge robustly."""
    robust = ~np.asarray(base["marginal"], dtype=bool)
    was, is_ = np.asarray(base["converged"], bool), np.asarray(now["converged"], bool)
    changed = np.flatnonzero(robust & (was != is_))
    out = [
        f"point {i}: {'converged' if was[i] else 'not converged'} -> "
        f"{'converged' if is_[i] else 'not converged'}"
        for i in changed
    ]
    settled = robust & was & is_
    for key, rel in MEDIAN_TOLERANCE.items():
        a = _median(np.asarray(base[key], dtype=float)[settled])
        b = _median(np.asarray(now[key], dtype=float)[settled])
        if (a is None) != (b is None) or (a is not None and abs(b - a) > rel * abs(a)):
            out.append(f"{key} median over the robust converged points {a} -> {b} ({rel:.0%})")
    if settled.any():
        a = float(np.mean(np.asarray(base["saturation"], dtype=float)[settled]))
        b = float(np.mean(np.asarray(now["saturation"], dtype=float)[settled]))
        if abs(b - a) > SATURATION_TOLERANCE:
            out.append(f"saturation {a:.4f} -> {b:.4f} (tolerance {SATURATION_TOLERANCE})")
    if "null_drift" in base and (np.asarray(base["null_drift"]) > 0).any():
        group, value = drift_groups(np.asarray(base["null_drift"], dtype=float))
        for g, v in enumerate(value):
            k = robust & (group == g) & (v > 0)
            a = _median(np.asarray(base["neighbourhood"], dtype=float)[k, 0])
            b = _median(np.asarray(now["neighbourhood"], dtype=float)[k, 0])
            if (a is None) != (b is None) or (
                a is not None and abs(b - a) > HEADLINE_TOLERANCE * abs(a)
            ):
                out.append(f"median Delta at a drift of {v:.3g} in the null space {a} -> {b}")
    return [f"{label}: {m}" for m in out]


# Every benchmark that names a reachability ceiling (nsa.benchmark.ceiling).
CEILINGS = [
    (system, name)
    for system, cls in ((n, get_system(n)) for n in system_names())
    for name, path in benchmark_files(cls).items()
    if load_benchmark(path).ceiling is not None
]


@pytest.mark.parametrize("system_name, name", CEILINGS)
def test_every_ceiling_is_current_for_its_benchmark_and_model(system_name, name):
    """A ceiling file is planned for its benchmark's task (horizon, tolerance, limits) and
    grid on the model as it is now; a changed one needs it planned again."""
    cls = get_system(system_name)
    path = benchmark_files(cls)[name]
    bench = load_benchmark(path)
    system = bench.make_system(cls)
    data = ceilings.read(path.parent / bench.ceiling)
    again = data.get("provenance", {}).get("command", "python -m nsa.reachability")
    assert data["task_sha256"] == ceilings.task_sha256(system, bench), (
        f"{bench.ceiling} is stale for {name}.toml or the model: plan it again with `{again}`"
    )
    starts = system.to_display(bench.initial_states(system))
    assert np.array_equal(np.asarray(data["starts"]), starts), (
        f"{bench.ceiling} was planned for another grid than {name}.toml's: plan it with `{again}`"
    )
    assert len(data["reached"]) == len(starts) == data["n"]


@pytest.mark.parametrize("system_name", system_names())
def test_every_system_has_a_ci_baseline(system_name):
    assert any(system == system_name for system, _ in CI_BENCHMARKS), (
        f"{system_name}: no benchmark with a ci_size"
    )


def _baseline(system_name: str, name: str):
    cls = get_system(system_name)
    folder = cls.results_dir() / name / "ci"
    bench = load_benchmark(benchmark_files(cls)[name])
    bench = bench.with_overrides(size=bench.ci_size)
    again = (
        f"python -m nsa.bench {system_name} --benchmark {name} --grid --size {bench.ci_size} "
        f"--marginal {REFERENCE_DIRECTIONS} --out {folder} --quiet"
    )
    assert (folder / "points.json").exists(), f"no CI baseline: make it with `{again}`"
    summary, points = results.read_summary(folder), results.read_points(folder)
    assert bench.to_json() == summary["benchmark"], (
        f"{folder} is stale for {name}.toml: regenerate it with `{again}`"
    )
    assert all("marginal" in c for c in points["controllers"].values()), (
        f"{folder} has no marginal check: regenerate it with `{again}`"
    )
    return bench, points


@pytest.mark.parametrize("system_name, name", CI_BENCHMARKS)
def test_robust_outcomes_and_medians_match_baseline(system_name, name):
    bench, points = _baseline(system_name, name)
    system = bench.make_system(get_system(system_name))  # the moved starts' system too
    moved = shifted(bench, system.initial_names, SHIFT)
    moved.check(system)
    _, initial, rollouts = sweep(system, moved, progress=False)
    assert not np.array_equal(initial, points["initial"])  # other bits from the start
    problems = [
        m
        for label, base in points["controllers"].items()
        for m in compare(label, base, rollouts[label].records)
    ]
    assert not problems, f"{system_name}/{name}: moved beyond tolerance: " + "; ".join(problems)


def test_a_robust_point_that_changes_its_outcome_fails_and_a_marginal_one_does_not():
    """The comparison itself, on a committed baseline against itself: nothing moved; one
    robust point's outcome changed is caught; the same change on a point marked marginal
    is not compared."""
    _, points = _baseline("unicycle", "baselines")
    base = points["controllers"]["nsa"]
    assert compare("nsa", base, base) == []
    now = {k: np.array(v) for k, v in base.items()}
    now["converged"][3] = ~now["converged"][3]
    assert compare("nsa", base, now)[0].startswith("nsa: point 3: ")
    marked = {**base, "marginal": np.eye(len(base["marginal"]), dtype=bool)[3]}
    assert not any("point" in m for m in compare("nsa", marked, now))


def test_a_moved_drift_headline_fails():
    """A drift benchmark's baseline against itself: nothing moved; its Delta grown by a
    fifth at the points of one size of cross-heading current is caught."""
    _, points = _baseline("underwater_vehicle", "current")
    base = points["controllers"]["psc"]
    assert compare("psc", base, base) == []
    group, value = drift_groups(np.asarray(base["null_drift"], dtype=float))
    now = {k: np.array(v) for k, v in base.items()}
    now["neighbourhood"][group == len(value) - 1] *= 1.2
    assert any("median Delta at a drift" in m for m in compare("psc", base, now))
