"""What the speed scripts share: the spread of a set of timings."""

from __future__ import annotations

import numpy as np


def spread(values) -> dict:
    """The median, min and max of `values`."""
    v = np.asarray(values, dtype=float)
    return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}
