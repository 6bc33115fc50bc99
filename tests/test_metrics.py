"""The practical-stability records: Delta over the final window, and the time to enter it."""

import numpy as np

from nsa.metrics import Tracker


def test_delta_and_the_time_to_enter_it():
    """Two measures, eight steps (the final window: steps 6-8). Point 0 settles by step 3
    and holds; point 1's second measure leaves its final Delta at step 5, so it enters
    only after that; point 2 is never in range of its Delta before the window."""
    t = Tracker(3, np.array([10.0, 10.0]), dt=0.5, horizon_steps=8)
    series = {  # step: (point 0, point 1, point 2) measures
        0: [[5, 5], [5, 5], [9, 9]],
        1: [[3, 1], [2, 2], [9, 9]],
        2: [[2, 1], [1, 1], [9, 9]],
        3: [[1, 1], [1, 1], [9, 9]],
        4: [[1, 1], [1, 1], [9, 9]],
        5: [[1, 1], [1, 3], [9, 9]],
        6: [[1, 0.5], [1, 1], [9, 9]],
        7: [[0.5, 0.5], [1, 1], [9, 9]],
        8: [[0.5, 0.5], [0.5, 1], [1, 1]],
    }
    for k, m in series.items():
        m = np.array(m, dtype=float)
        t.observe(k, m)
        t.sample(k, m)
    rec = t.records(np.array(series[8], dtype=float), np.zeros(3, bool))
    np.testing.assert_array_equal(rec["neighbourhood"], [[1, 0.5], [1, 1], [9, 9]])
    # point 0: every measure within (1, 0.5) from step 6 on (step 5's 1 > 0.5 is outside)
    np.testing.assert_allclose(rec["time_to_neighbourhood"], [6 * 0.5, 6 * 0.5, 0.0])
