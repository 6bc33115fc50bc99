"""The closed loop's lanes: sub-batches run side by side give the outcome of one batch."""

import numpy as np
import pytest

from nsa.rollout import Rollout, concatenate, rollout
from nsa.spec import benchmark_path, load_benchmark
from nsa.systems import SYSTEMS

# Every system's default benchmark, those whose system keeps state per batch (a current
# that varies in space, an online current estimate: each lane needs its own), and a jump,
# whose runs stop at touchdown, so that a lane can end before another.
CASES = [(name, None, 0.4) for name in SYSTEMS] + [
    ("underwater_vehicle", "vortex", 0.4),
    ("underwater_vehicle", "current_estimated", 0.4),
    ("tailed_robot", "jump", 1.5),
]


def run(name, benchmark, lanes, points=12, horizon=0.4):
    cls = SYSTEMS[name]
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
def test_default_lanes_give_the_outcome_of_one_batch(name):
    # 128 starts on 2 threads: two lanes of 64 possible, so the default probes a copy of
    # the system for what a step costs (the unicycle's: lanes; the vehicle's: one Batch);
    # neither the probe nor the choice may change what the sweep computes.
    one = run(name, None, 1, points=128, horizon=0.1)
    default = run(name, None, None, points=128, horizon=0.1)
    for key, value in one.records.items():
        np.testing.assert_array_equal(value, default.records[key], err_msg=key)
    np.testing.assert_array_equal(one.trajectory, default.trajectory)


@pytest.mark.parametrize("lanes", [0, 13])
def test_bad_lanes_rejected(lanes):
    with pytest.raises(ValueError, match="lanes"):
        run("unicycle", None, lanes)


def test_concatenate_counts_a_record_missing_in_a_block_as_zero():
    """The merge of lanes and of a sweep's chunks (nsa.scale): a controller event that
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
