"""Where the package's own systems keep their files: the folder that holds `models/` (the
MJCF), `benchmarks/` (the benchmark files) and, in a source checkout, `results/` (the
committed reference runs and CI baselines).

In a source checkout or an editable install it is the repository, beside `nsa/`; the wheel
carries the models and benchmark files inside the package as `nsa/data/` (pyproject's
force-include). Both are found through importlib.resources, so that a wheel install works
from any folder. A system of another package keeps its files in a home of its own
(`System.home`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def home() -> Path:
    """The folder of the package's models/, benchmarks/ and (in a checkout) results/."""
    packaged = resources.files("nsa") / "data"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(str(resources.files("nsa"))).parent
