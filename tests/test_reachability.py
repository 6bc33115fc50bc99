"""The reachability ceiling: the momentum twin against MuJoCo, the planner reaching what it
can and not what it cannot, and a sweep reading its ceiling file (matched, raised, stale)."""

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from nsa import reachability, report
from nsa.benchmark import benchmark_path, load_benchmark
from nsa.benchmark import ceiling as ceilings
from nsa.core.errors import SpecError
from nsa.reachability import TWIN_DT, Budget, PathFollower, plan
from nsa.run.rollout import rollout
from nsa.run.sweep import sweep
from nsa.systems import OneData, get_system
from nsa.systems.momentum_twin import MomentumTwin, start_momentum, start_quat


@pytest.fixture(scope="module")
def flight():
    cls = get_system("tailed_robot")
    bench = load_benchmark(benchmark_path(cls, "flight"))
    return bench.make_system(cls), bench


def starts(system, rows):
    """Starts in file units (attitude, tail pitch and yaw, spin) 15 m up."""
    rows = np.atleast_2d(rows)
    x = np.zeros((len(rows), 11))
    x[:, :5] = rows[:, :5]
    x[:, 6] = 15.0
    x[:, 8:] = rows[:, 5:8] if rows.shape[1] > 5 else 0.0
    return system.to_internal(x)


@pytest.mark.parametrize("spin, within", [(0.0, 1.0), (60.0, 3.0)], ids=["no momentum", "spinning"])
def test_the_twin_turns_the_body_as_mujoco_does(flight, spin, within):
    """Random tail paths through the stops, followed on MuJoCo and come to rest before the
    end: the twin's attitude error at
    the end is MuJoCo's within 1 deg after turns of 30 to 150 deg (1%), and within 3 deg
    spinning at 60 deg/s, where the spin loads the servos and their paths lag the plan's."""
    system, _ = flight
    rng = np.random.default_rng(3)
    x0 = starts(system, np.c_[rng.uniform(-40, 40, (6, 3)), rng.uniform(-80, 80, (6, 2)),
                              np.full((6, 3), spin / np.sqrt(3))])  # fmt: skip
    twin = MomentumTwin.of(system, x0[0])
    knots = rng.uniform(-1.5, 1.5, (6, 8, 2))
    knots[:, -1] = knots[:, -2]  # at rest over the last eighth: the follower catches up
    steps = round(1.0 / TWIN_DT)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    args = (start_quat(x0), system.setup(x0)[:, :2].copy(), start_momentum(system, x0))
    _, final, _, qs, us = twin.run(*args, knots, steps, TWIN_DT, level, True)
    follower = PathFollower(system, qs, us)
    r = rollout(system, follower, x0, np.zeros(3), 1.0, np.array([2.0]), progress=False,
                observer=follower.observe)  # fmt: skip
    e = system.error(np.zeros(3), np.deg2rad(r.records["final_state"]))
    assert np.rad2deg(np.linalg.norm(final, axis=1)).min() > 30
    np.testing.assert_allclose(np.rad2deg(final), np.rad2deg(e), atol=within)


def test_the_planner_reaches_an_easy_start_and_not_an_impossible_one(flight):
    """A 30 deg yaw is reached within the flight's 1.5 s and replayed on MuJoCo; 60 deg of
    pitch in 0.25 s is not: the tail cannot turn the body that far that fast."""
    system, bench = flight
    easy = replace(bench, grid=replace(bench.grid, components={
        **bench.grid.components, "rx": 0.0, "ry": 0.0, "rz": 30.0, "tail_pitch": 0.0,
        "tail_yaw": 0.0}))  # fmt: skip
    assert plan(system, easy, Budget(8, 20, 2), progress=False)["reached"].all()
    hard = replace(easy, horizon=0.25, grid=replace(easy.grid, components={
        **easy.grid.components, "rz": 0.0, "ry": 60.0}))  # fmt: skip
    found = plan(system, hard, Budget(8, 20, 2), progress=False)
    assert not found["reached"].any() and np.rad2deg(found["twin_angle"]).min() > 10


def ceiling_of(path, system, bench, reached):
    data = {
        "task_sha256": ceilings.task_sha256(system, bench),
        "planner": {"method": "test", "knots": 1, "iterations": 1, "restarts": 1},
        "starts": system.to_display(bench.initial_states(system)).tolist(),
        "reached": list(reached),
    }
    path.write_text(json.dumps(data))
    return path


def test_a_sweep_reads_its_ceiling_and_a_controller_raises_it(flight, tmp_path):
    system, bench = flight
    small = bench.with_overrides(size=2)  # its 32 corners lie on the full grid
    n_full = len(bench.initial_states(system))
    path = ceiling_of(tmp_path / "c.json", system, bench, [True] * 10 + [False] * (n_full - 10))
    corners = system.to_display(small.initial_states(system))
    full = system.to_display(bench.initial_states(system))
    planned = np.array([np.flatnonzero((np.abs(full - c) < 1e-9).all(axis=1))[0] < 10
                        for c in corners])  # fmt: skip
    converged = {"a": np.zeros(32, dtype=bool), "b": np.zeros(32, dtype=bool)}
    beyond = np.flatnonzero(~planned)[:3]
    converged["b"][beyond] = True
    converged["a"][np.flatnonzero(planned)[:1]] = True
    summary, reached = ceilings.for_sweep(system, bench, path, corners, converged)
    assert summary["n"] == 32 and summary["uncovered"] == 0 and summary["current"]
    assert summary["planner_converged"] == planned.sum()
    assert summary["converged"] == planned.sum() + 3 and summary["raised_by"] == {"b": 3}
    assert len(summary["unreached"]) == 32 - summary["converged"]
    assert ceilings.share(converged["b"], reached) == pytest.approx(3 / summary["converged"])


def test_a_ceiling_is_stale_when_the_task_changes(flight, tmp_path):
    system, bench = flight
    path = ceiling_of(tmp_path / "c.json", system, bench, [False] * 500)
    starts_ = system.to_display(bench.initial_states(system))
    longer = replace(bench, horizon=2.0)
    assert not ceilings.for_sweep(system, longer, path, starts_, {})[0]["current"]
    corners = bench.with_overrides(size=2)  # a reduced grid: the same task, its own starts
    assert ceilings.for_sweep(system, corners, path, starts_[:3], {})[0]["current"]
    regained = replace(bench, controllers={})  # controllers do not decide reachability
    assert ceilings.for_sweep(system, regained, path, starts_, {})[0]["current"]


def test_a_missing_or_foreign_ceiling_file_is_one_line(flight, tmp_path):
    system, bench = flight
    with pytest.raises(SpecError, match="cannot read ceiling file"):
        ceilings.read(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text('{"planner": {}}')
    with pytest.raises(SpecError, match="not a ceiling file .no reached, starts, task_sha256"):
        ceilings.read(tmp_path / "bad.json")


def test_the_command_refuses_a_benchmark_without_a_ceiling(capsys):
    assert reachability.main(["floating_arm", "default", "--quiet"]) == 2
    assert "names no ceiling file" in capsys.readouterr().err


def test_the_twin_knows_where_the_tail_clears_the_floor(flight):
    """The twin's landing clearance at a tail pose is MuJoCo's standing level there (to
    0.1 mm): the tail straight down is 5 cm into the floor, straight back 6 cm above it."""
    system, _ = flight
    x0 = starts(system, [[0, 0, 0, -90, 0], [0, 0, 0, 0, 0], [0, 0, 0, -40, 60]])
    x0[:, 6] = 0.0  # standing on the floor
    twin = MomentumTwin.of(system, x0[0])
    steps = np.zeros(3, dtype=int)  # no motion: the clearance of the start pose
    args = (start_quat(x0), system.setup(x0)[:, :2].copy(), np.zeros((3, 3)))
    _, _, clear, _, _ = twin.run(*args, np.zeros((3, 1, 2)), steps, TWIN_DT, np.eye(4)[0])
    data = mujoco.MjData(system.model)
    truth = []
    for x in x0:
        system.set_state(OneData(data), x[None])
        mujoco.mj_forward(system.model, data)
        truth.append(system.landing_clearance(OneData(data))[0])
    np.testing.assert_allclose(clear, truth, atol=1e-4)
    assert truth[0] < -0.04 and truth[1] > 0.05


def test_the_twin_reads_its_tables_at_their_edges_and_inside_them_only(flight):
    """J_b and I_c^-1 beyond the tail's range are the edge's; at a NaN joint (a planner's
    sample gone wrong) the first node's, where an undefined table index read outside the
    tables and crashed the process."""
    system, _ = flight
    twin = MomentumTwin.of(system, starts(system, [[0, 0, 0, 0, 0]])[0])
    lo, hi = system.stops.range.T
    q = np.array([lo - 1.0, hi + 1.0, [np.nan, 0.0], [0.0, np.nan], lo, hi])
    jacobian, inertia_inv = twin.at(q)
    np.testing.assert_array_equal(jacobian[[0, 1]], jacobian[[4, 5]])
    np.testing.assert_array_equal(inertia_inv[[0, 1]], inertia_inv[[4, 5]])
    assert np.isfinite(jacobian).all() and np.isfinite(inertia_inv).all()
    np.testing.assert_allclose(jacobian[2], twin.at(np.array([[lo[0], 0.0]]))[0][0])


def test_a_report_gives_the_ceiling_and_each_controllers_share(flight, tmp_path):
    """A sweep of the CI corners against a ceiling file whose planner reached nothing: NSA's
    starts raise the ceiling, the report's ceiling row counts them, NSA holds all of it."""
    system, bench = flight
    spec = tmp_path / "flight.toml"
    spec.write_text(benchmark_path(type(system), "flight").read_text())
    n = len(bench.initial_states(system))
    ceiling_of(tmp_path / bench.ceiling, system, bench, [False] * n)
    corners = bench.with_overrides(size=2, controllers=["ikc", "nsa"])
    summary, _, _ = sweep(system, corners, benchmark_file=spec, progress=False)
    summary["command"] = "python -m nsa.bench tailed_robot --grid --size 2"
    c, nsa = summary["ceiling"], summary["controllers"]["nsa"]
    assert c["current"] and c["planner_converged"] == 0 and c["raised_by"]["nsa"] > 0
    assert nsa["share_of_ceiling"] == pytest.approx(nsa["converged"] / c["converged"])
    text = report.markdown(summary)
    assert f"| **ceiling** | {100 * c['converged_fraction']:.1f}% ({c['converged']}/32)" in text
    assert f"nsa raised the ceiling: it reached {c['raised_by']['nsa']} starts" in text
    assert f"The {32 - c['converged']} starts nobody reached" in text
