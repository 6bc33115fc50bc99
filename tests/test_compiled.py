"""nsa.core.compiled: what a run says about compiling."""

from __future__ import annotations

import os
import re
import subprocess
import sys

BUILD = """
import time
import numpy as np
from nsa.core.linalg import pinv_mv
start = time.perf_counter()
pinv_mv.batch(np.eye(3)[:, :2], np.ones(3))
print(time.perf_counter() - start)
"""


def _build(cache) -> subprocess.CompletedProcess:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))  # numba's cache, empty at first
    proc = subprocess.run(
        [sys.executable, "-c", BUILD], capture_output=True, text=True, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def test_a_first_build_reports_its_whole_compile_and_a_second_nothing(tmp_path):
    """numba compiles a generalized ufunc's own kernel without the compile event its
    helpers fire: the time a first run reports is the whole build's, not its helpers'
    alone; a run that loads the kernel from the cache says nothing of compiling."""
    first = _build(tmp_path)
    built = float(first.stdout)
    said = re.search(r"nsa: compiled in ([0-9.]+) s", first.stderr)
    assert said is not None, first.stderr
    assert float(said.group(1)) >= round(0.9 * built, 1), (said.group(0), built)
    second = _build(tmp_path)
    assert "compil" not in second.stderr, second.stderr
    assert float(second.stdout) < built
