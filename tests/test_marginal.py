"""Marginal points: an outcome that a perturbation far below any sensor's resolution flips is
flagged, a robust one is not, and the flags do not depend on how the sweep is chunked."""

import json

import numpy as np
import pytest

from nsa import bench
from nsa.benchmark import benchmark_path, load_benchmark
from nsa.benchmark.grid import Axis, Grid
from nsa.run import marginal
from nsa.run.rollout import run_episode
from nsa.run.sweep import run_block
from nsa.systems import get_system


def test_a_start_moves_by_1e_9_of_the_grid_scale_in_a_direction_keyed_by_its_index():
    grid = Grid({"x": Axis(-3.0, 3.0, 5), "y": Axis(0.0, 2.0, 3), "heading": 90.0})
    scale = marginal.grid_scale(grid, ("x", "y", "heading"))
    np.testing.assert_array_equal(scale, [6.0, 2.0, 0.0])  # a swept axis's span; fixed: 0
    x0 = np.full((4, 3), 1.5)
    moved = marginal.perturbed(x0, scale, np.arange(10, 14), draw=0)
    assert (moved[:, 2] == 1.5).all()  # a fixed value stays exact
    step = np.linalg.norm((moved - x0)[:, :2] / scale[:2], axis=1)
    np.testing.assert_allclose(step, marginal.PERTURBATION, rtol=1e-6)
    # point 12 moves alike whatever batch it is in; another draw moves it elsewhere
    alone = marginal.perturbed(x0[:1], scale, np.array([12]), draw=0)
    np.testing.assert_array_equal(alone[0], moved[2])
    other = marginal.perturbed(x0[:1], scale, np.array([12]), draw=1)
    assert (np.abs(other - alone) > 1e-3 * marginal.PERTURBATION).any()


def _baselines_json(horizon: float, **controllers) -> dict:
    """The unicycle's baselines benchmark on its CI grid, with `controllers`."""
    cls = get_system("unicycle")
    b = load_benchmark(benchmark_path(cls, "baselines")).with_overrides(size=3, horizon=horizon)
    data = b.to_json()
    data["controllers"] = controllers
    return data


def test_the_published_polar_law_at_the_goal_is_marginal_and_nsa_is_robust():
    """Aicardi's published law (no goal resolution) kicks the heading at random once the
    robot stalls micrometres from the goal (nsa/control/unicycle_polar.py): on these starts
    the outcome flips with the start moved by 1e-9. NSA's outcomes hold."""
    data = _baselines_json(
        30.0,
        aicardi={"k_v": 1.0, "k_a": 2.0, "h": 4.0, "resolution": 0.0},
        nsa={"K": [1.0, 1.0, 1.0], "kK": 0.7, "kN": 2.1, "orient_band": 0.1},
    )
    polar = run_block("unicycle", data, "aicardi", 0, 4, threads=1, marginal=4)
    nsa = run_block("unicycle", data, "nsa", 0, 4, threads=1, marginal=2)
    assert polar.records["marginal"].any()
    assert not nsa.records["marginal"].any() and nsa.records["converged"].all()


@pytest.mark.parametrize(
    "benchmark, label, noise",
    [("baselines", "nsa", {}), ("tight_limits", "nsa_qp", {}), ("paper", "nsa", {"x": 0.01})],
)
def test_the_check_leaves_the_outcome_as_it_is(benchmark, label, noise):
    """The moved copies run beside the starts in one batch; the starts' records are those
    of the unchecked run, bit for bit (each simulation is independent of its company; a
    copy senses its own start's noise)."""
    cls = get_system("unicycle")
    b = load_benchmark(benchmark_path(cls, benchmark)).with_overrides(size=2, horizon=2.0)
    data = b.to_json()
    data["sensing"]["noise"] = noise
    on = run_block("unicycle", data, label, 0, 4, threads=1, marginal=2)
    off = run_block("unicycle", data, label, 0, 4, threads=1)
    assert set(on.records) - set(off.records) == {"marginal"}
    for key, value in off.records.items():
        np.testing.assert_array_equal(on.records[key], value)
    np.testing.assert_array_equal(on.trajectory, off.trajectory)
    np.testing.assert_array_equal(on.times, off.times)


def test_a_copy_moved_by_nothing_runs_its_start_again_noise_and_all(monkeypatch):
    """With the move made zero, every copy in the batch is its start run again: the same
    sensor noise (keyed by the start's index, not the copy's place in the batch), the same
    records, and no point marginal."""
    from nsa.run import sweep

    runs = []
    monkeypatch.setattr(sweep, "perturbed", lambda x0, scale, points, k: x0.copy())
    monkeypatch.setattr(
        sweep, "run_episode", lambda *a, **kw: runs.append(run_episode(*a, **kw)) or runs[-1]
    )
    cls = get_system("unicycle")
    b = load_benchmark(benchmark_path(cls, "paper")).with_overrides(size=2, horizon=1.0)
    data = b.to_json()
    data["sensing"]["noise"] = {"x": 0.02, "heading": 2.0}
    out = run_block("unicycle", data, "nsa", 0, 4, threads=1, marginal=2)
    assert not out.records["marginal"].any()
    whole = runs[0]
    for key, value in whole.records.items():
        copies = np.asarray(value).reshape(3, 4, *np.shape(value)[1:])
        for copy in copies[1:]:
            np.testing.assert_array_equal(copy, copies[0], err_msg=key)


def test_the_flags_are_in_the_table_and_files_and_independent_of_the_chunking(tmp_path):
    args = ["unicycle", "--grid", "--size", "2", "--horizon", "0.3", "--marginal", "2"]
    args += ["--threads", "1", "--quiet"]
    assert bench.main([*args, "--out", str(tmp_path / "whole")]) == 0
    assert bench.main([*args, "--chunk-size", "3", "--out", str(tmp_path / "chunked")]) == 0
    for name in ("whole", "chunked"):
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        for s in summary["controllers"].values():
            assert s["marginal"]["n"] == len(s["marginal"]["points"])
        report = (tmp_path / name / "report.md").read_text()
        assert "robust / marginal" in report
    whole, chunked = (
        json.loads((tmp_path / name / "points.json").read_text()) for name in ("whole", "chunked")
    )
    for label in whole["controllers"]:
        assert len(whole["controllers"][label]["marginal"]) == 4
        assert whole["controllers"][label]["marginal"] == chunked["controllers"][label]["marginal"]
