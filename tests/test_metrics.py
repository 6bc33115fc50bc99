"""The practical-stability records: Delta over the final window, and the time to reach it."""

import numpy as np
import pytest

from nsa.run.metrics import Tracker

DT, STEPS = 0.5, 40  # a 20 s horizon; the final window is 15-20 s


def track(series: np.ndarray, tolerance: float) -> dict:
    """The records of one measure per point, `series` (STEPS + 1, B), sampled every step."""
    t = Tracker(series.shape[1], np.array([tolerance]), dt=DT, horizon_steps=STEPS)
    for k, m in enumerate(series):
        t.observe(k, m[:, None])
        t.sample(k, m[:, None])
    return t.records(series[-1][:, None], np.zeros(series.shape[1], bool))


def test_delta_is_the_largest_value_over_the_final_quarter():
    time = np.arange(STEPS + 1) * DT
    bump = np.where(time == 16.0, 3.0, 0.1)  # one excursion inside the window
    late = np.where(time == 14.5, 3.0, 0.1)  # one just before it
    rec = track(np.stack([bump, late], axis=1), tolerance=0.01)
    np.testing.assert_array_equal(rec["neighbourhood"][:, 0], [3.0, 0.1])


@pytest.mark.parametrize(
    "size, tau, offset, expected",
    [
        (1.0, 1.0, 0.0, 5.0),  # fast decay to zero: within the tolerance 0.01 from ln(100) s
        # slow: converges at 4 ln(100) = 18.4 s, inside the final window, so Delta = e^-3.75
        # is above the tolerance, and 2 Delta is reached from 4 ln(21.3) = 12.2 s
        (1.0, 4.0, 0.0, 12.5),
        (3.0, 1.0, 0.5, 2.0),  # settles on 0.5: within 2 Delta = 1 from ln(6) = 1.8 s
        (3.0, 3.0, 0.5, 5.5),  # settles slowly: from 3 ln(6) = 5.4 s
        # too slow for the horizon: Delta = 3 e^-3.75, within 2 Delta from 4 ln(21.3) s
        (3.0, 4.0, 0.0, 12.5),
    ],
)
def test_the_time_to_reach_the_neighbourhood_tells_fast_from_slow(size, tau, offset, expected):
    """Errors decaying at e^(-t / tau), to zero or to an offset. Within Delta itself every
    one of them would be from the final window's start, 15 s, whatever tau: the time to
    reach the neighbourhood is that of max(2 Delta, tolerance), resolved to the samples."""
    time = np.arange(STEPS + 1) * DT
    series = (offset + size * np.exp(-time / tau))[:, None]
    rec = track(series, tolerance=0.01)
    assert rec["time_to_neighbourhood"][0] == pytest.approx(expected)


def test_a_run_that_stays_outside_reaches_its_neighbourhood_at_once():
    """A stalled error (IKC on the null line) is its own neighbourhood from the start."""
    rec = track(np.full((STEPS + 1, 1), 2.0), tolerance=0.01)
    assert rec["neighbourhood"][0, 0] == 2.0 and rec["time_to_neighbourhood"][0] == 0.0


def test_delta_is_grouped_by_the_drift_no_input_cancels():
    """by_null_drift: one row per distinct drift in the null space (a lattice's), with its
    median Delta and convergence; random drifts are binned by quantile; no drift, no rows."""
    from nsa.run.metrics import DRIFT_GROUPS, by_null_drift

    drift = np.array([0.0, 0.0, 0.1, 0.1, 0.2, 0.2])
    records = {
        "null_drift": drift,
        "converged": np.array([True, False, False, False, False, False]),
        "neighbourhood": np.array([[0.01], [0.03], [1.0], [2.0], [4.0], [6.0]]),
    }
    rows = by_null_drift(records, ["position"])["by_null_drift"]
    assert [r["null_drift"] for r in rows] == [0.0, 0.1, 0.2]
    assert [r["neighbourhood_p50"]["position"] for r in rows] == [0.02, 1.5, 5.0]
    assert [(r["converged"], r["n"]) for r in rows] == [(1, 2), (0, 2), (0, 2)]
    many = np.linspace(0.0, 1.0, 100)
    binned = by_null_drift(
        {"null_drift": many, "converged": np.zeros(100, bool), "neighbourhood": many[:, None]},
        ["position"],
    )["by_null_drift"]
    assert len(binned) == DRIFT_GROUPS and sum(r["n"] for r in binned) == 100
    assert by_null_drift({**records, "null_drift": np.zeros(6)}, ["position"]) == {}
