"""The closed loop's lanes: sub-batches run side by side give the outcome of one batch; its
episode, from a benchmark or built directly, with the sampled steps its caller picks."""

import numpy as np
import pytest

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.run.lanes import default_lanes
from nsa.run.rollout import Episode, Rollout, concatenate, rollout, run_episode, sampled_steps
from nsa.systems import get_system, system_names

# Every system's default benchmark, those whose system keeps state per batch (a current
# that varies in space, an online current estimate: each lane needs its own), and a jump,
# whose runs stop at touchdown, so that a lane can end before another.
CASES = [(name, None, 0.4) for name in system_names()] + [
    ("underwater_vehicle", "vortex", 0.4),
    ("underwater_vehicle", "current_estimated", 0.4),
    ("tailed_robot", "jump", 1.5),
]


def run(name, benchmark, lanes, points=12, horizon=0.4):
    cls = get_system(name)
    bench = load_benchmark(benchmark_path(cls, benchmark))
    system = bench.make_system(cls, None)
    x0 = bench.initial_states(system)
    x0 = x0[np.linspace(0, len(x0) - 1, points).astype(int)]
    label = list(bench.controllers)[-1]
    return rollout(
        system,
        bench.build_controllers()[label],
        x0,
        bench.target_state(system),
        horizon,
        bench.tolerances(system),
        sensing=bench.sensing,
        limiting=bench.limiting(label),
        nthread=2,
        lanes=lanes,
        progress=False,
    )


@pytest.mark.parametrize("name,benchmark,horizon", CASES)
def test_lanes_give_the_outcome_of_one_batch(name, benchmark, horizon):
    one = run(name, benchmark, 1, horizon=horizon)
    three = run(name, benchmark, 3, horizon=horizon)
    assert one.records.keys() == three.records.keys()
    for key, value in one.records.items():
        np.testing.assert_array_equal(value, three.records[key], err_msg=key)
    np.testing.assert_array_equal(one.trajectory, three.trajectory)
    assert np.isfinite(one.trajectory).any()  # the comparison is not of NaN alone


@pytest.mark.parametrize("name", ["unicycle", "underwater_vehicle"])
@pytest.mark.parametrize("points", [127, 128])
def test_default_lanes_give_the_outcome_of_one_batch(name, points):
    # on 2 threads: 127 starts run in one Batch, 128 in two lanes of 64 (default_lanes);
    # neither may change what the sweep computes
    one = run(name, None, 1, points=points, horizon=0.1)
    default = run(name, None, None, points=points, horizon=0.1)
    for key, value in one.records.items():
        np.testing.assert_array_equal(value, default.records[key], err_msg=key)
    np.testing.assert_array_equal(one.trajectory, default.trajectory)


def test_default_lanes_give_each_lane_its_share_of_starts():
    assert default_lanes(127, 2) == 1 and default_lanes(128, 2) == 2
    assert default_lanes(10_000, 2) == 2 and default_lanes(10_000, 1) == 1
    assert default_lanes(200, 4) == 3  # as many lanes as get MIN_LANE_POINTS each
    assert default_lanes(0, 2) == 1


@pytest.mark.parametrize("lanes", [0, 13])
def test_bad_lanes_rejected(lanes):
    with pytest.raises(ValueError, match="lanes"):
        run("unicycle", None, lanes)


def test_concatenate_counts_a_record_missing_in_a_block_as_zero():
    """The merge of lanes and of a sweep's chunks (nsa.run.scale): a controller event that
    one block never raised has no record there, and counts zero steps for its points."""
    times = np.array([0.0, 0.1])

    def part(n, **events):
        records = {"converged": np.ones(n, dtype=bool), **events}
        return Rollout(records, times, np.zeros((n, 2, 3), dtype=np.float32))

    merged = concatenate(
        [part(2), part(3, active_set=np.array([4, 0, 1])), part(1, qp_fallback=np.array([7]))]
    )
    assert list(merged.records) == ["converged", "active_set", "qp_fallback"]
    np.testing.assert_array_equal(merged.records["active_set"], [0, 0, 4, 0, 1, 0])
    np.testing.assert_array_equal(merged.records["qp_fallback"], [0, 0, 0, 0, 0, 7])
    assert merged.records["active_set"].dtype == np.int64
    assert merged.trajectory.shape == (6, 2, 3) and merged.times is times


def test_an_episode_from_its_benchmark_runs_as_the_keyword_rollout():
    cls = get_system("unicycle")
    bench = load_benchmark(benchmark_path(cls, None)).with_overrides(horizon=0.4)
    system = bench.make_system(cls, None)
    x0 = bench.initial_states(system)
    x0 = x0[np.linspace(0, len(x0) - 1, 12).astype(int)]  # as run() picks them
    label = list(bench.controllers)[-1]
    controller = bench.build_controllers()[label]
    episode = Episode.from_benchmark(bench, system, label, simulations=len(x0))
    assert episode.steps == round(0.4 / system.dt)
    assert episode.limiting == bench.limiting(label) and episode.sensing == bench.sensing
    by_episode = run_episode(system, controller, episode, x0, nthread=2, progress=False)
    by_keywords = run("unicycle", None, None, points=12)
    for key, value in by_keywords.records.items():
        np.testing.assert_array_equal(value, by_episode.records[key], err_msg=key)
    np.testing.assert_array_equal(by_keywords.times, by_episode.times)
    np.testing.assert_array_equal(by_keywords.trajectory, by_episode.trajectory)


def test_the_caller_picks_the_sampled_steps():
    """Sampled steps given: the states of those steps, as every-step sampling has them."""
    cls = get_system("unicycle")
    bench = load_benchmark(benchmark_path(cls, None))
    system = bench.make_system(cls, None)
    x0 = bench.initial_states(system)[:4]
    controller = bench.build_controllers()["nsa"]
    target, tolerance = bench.target_state(system), bench.tolerances(system)

    def trajectory(sampled):
        episode = Episode(target, tolerance, 50, np.asarray(sampled), bench.sensing)
        r = run_episode(system, controller, episode, x0, nthread=1, progress=False)
        np.testing.assert_allclose(r.times, np.asarray(sampled) * system.dt)
        return r.trajectory

    every = trajectory(np.arange(51))
    np.testing.assert_array_equal(trajectory([0, 7, 20, 50]), every[:, [0, 7, 20, 50]])
    rule = sampled_steps(50, len(x0), system.n, record_samples=10)
    np.testing.assert_array_equal(rule, np.r_[0:51:6, 50])
    np.testing.assert_array_equal(trajectory(rule), every[:, rule])


@pytest.mark.parametrize(
    "change,message",
    [
        ({"limiting": "squash"}, "limiting must be one of scale, clip"),
        ({"steps": 0}, "steps must be a whole number"),
        ({"steps": 2.5}, "steps must be a whole number"),
        ({"sampled": np.array([0, 5])}, "sampled must be increasing steps"),
        ({"sampled": np.array([0, 5, 5, 10])}, "sampled must be increasing steps"),
        ({"sampled": np.array([-1, 10])}, "sampled must be increasing steps"),
        ({"sampled": np.array([0.0, 10.0])}, "sampled must be increasing steps"),
        ({"sampled": np.array([], dtype=int)}, "sampled must be increasing steps"),
    ],
)
def test_bad_episode_rejected(change, message):
    given = {"steps": 10, "sampled": np.array([0, 5, 10]), "limiting": "scale", **change}
    with pytest.raises(ValueError, match=message):
        Episode(np.zeros(3), np.ones(2), **given)
