"""Controllers of one's own, by import path: the example of docs/controllers.md run as
written, and every way a plug-in can fail (bad path, wrong shape, raising, finite
nowhere)."""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import run_bench

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "controllers.md"

BAD = """
from dataclasses import dataclass
import numpy as np
from nsa.control import BaseController

@dataclass(frozen=True)
class WrongShape(BaseController):
    def command(self, e, J, f, limits=None):
        return np.zeros((len(e), 3))  # one input too many

@dataclass(frozen=True)
class Raises(BaseController):
    gain: float = 1.0
    def command(self, e, J, f, limits=None):
        raise RuntimeError("boom")

@dataclass(frozen=True)
class NaNs(BaseController):
    def command(self, e, J, f, limits=None):
        return np.full((len(e), 2), np.nan)  # finite nowhere: broken, not singular

@dataclass(frozen=True)
class Infs(BaseController):
    def command(self, e, J, f, limits=None):
        return np.full((len(e), 2), np.inf)

class NotAController:
    pass
"""


def doc_example(name: str = "my_controllers.py") -> str:
    text = DOC.read_text()
    return re.search(
        rf"<!-- example: {re.escape(name)}.*?-->\n```python\n(.*?)```", text, re.S
    ).group(1)


@pytest.fixture
def plugins(tmp_path):
    (tmp_path / "my_controllers.py").write_text(doc_example())
    (tmp_path / "my_kernels.py").write_text(doc_example("my_kernels.py"))
    (tmp_path / "bad_controllers.py").write_text(BAD)
    return tmp_path


def bench(folder, *args):
    return run_bench(
        *[
            "unicycle",
            "--grid",
            "--size",
            "2",
            "--horizon",
            "0.5",
            "--threads",
            "1",
            "--quiet",
            "--controllers",
            "ikc",
            "--out",
            str(folder / "out"),
            *args,
        ],
        cwd=folder,
        path=[folder, ROOT],
        timeout=300,
    )


def summary(folder):
    return json.loads((folder / "out" / "summary.json").read_text())["controllers"]


def test_the_documented_per_point_law_is_the_batched_one_and_runs(plugins):
    """The compiled per-point example (docs/controllers.md) gives the numpy example's
    commands, batched and for one point, and runs through the CLI."""
    sys.path.insert(0, str(plugins))
    try:
        from my_controllers import DampedIK
        from my_kernels import CompiledDampedIK, damped_ik
    finally:
        sys.path.remove(str(plugins))
    rng = np.random.default_rng(3)
    e, J, f = rng.normal(size=(50, 3)), rng.normal(size=(50, 3, 2)), rng.normal(size=(50, 3))
    gains = dict(K=(1.0, 2.0, 0.5), kK=0.35, mu=0.1)
    u = CompiledDampedIK(**gains).command(e, J, f)
    np.testing.assert_allclose(u, DampedIK(**gains).command(e, J, f), rtol=1e-10, atol=1e-12)
    one = damped_ik.batch(e[0], J[0], f[0], np.asarray(gains["K"]), gains["kK"], gains["mu"])
    np.testing.assert_array_equal(one, u[0])
    proc = bench(plugins, "--controller", "my_kernels:CompiledDampedIK", "--gain", "K=1,1,1")
    assert proc.returncode == 0, proc.stderr
    assert set(summary(plugins)) == {"ikc", "compiled_damped_ik"}


def test_the_documented_example_runs_beside_the_benchmarks_controllers(plugins):
    proc = bench(
        plugins,
        "--controller",
        "my_controllers:DampedIK",
        "--gain",
        "K=1,1,1",
        "--gain",
        "kK=0.35",
        "--gain",
        "mu=0.0",
    )
    assert proc.returncode == 0, proc.stderr
    s = summary(plugins)
    assert set(s) == {"ikc", "damped_ik"}
    assert s["damped_ik"]["gains"] == {"K": [1.0, 1.0, 1.0], "kK": 0.35, "mu": 0.0}
    # mu = 0 is IKC: the same law through the same physics gives the same numbers
    for m in ("position", "heading"):
        assert s["damped_ik"]["final_error"][m] == pytest.approx(
            s["ikc"]["final_error"][m], rel=1e-6
        )
    assert s["damped_ik"]["diverged"] == 0


def test_gains_from_a_file_and_a_type_path_in_a_benchmark_file(plugins):
    (plugins / "g.toml").write_text("K = [1.0, 1.0, 1.0]\nkK = 0.35\nmu = 0.2\n")
    proc = bench(
        plugins,
        "--controller",
        "my_controllers:DampedIK",
        "--gains",
        str(plugins / "g.toml"),
        "--gain",
        "mu=0.1",
    )
    assert proc.returncode == 0, proc.stderr
    assert summary(plugins)["damped_ik"]["gains"]["mu"] == 0.1  # --gain after --gains
    spec = (ROOT / "benchmarks/unicycle/paper.toml").read_text() + (
        '\n[controllers.damped]\ntype = "my_controllers:DampedIK"\nK = [1.0, 1.0, 1.0]\n'
    )
    (plugins / "spec.toml").write_text(spec)
    proc = run_bench(
        *[
            "unicycle",
            "--benchmark",
            str(plugins / "spec.toml"),
            "--grid",
            "--size",
            "2",
            "--horizon",
            "0.5",
            "--threads",
            "1",
            "--quiet",
            "--controllers",
            "damped",
            "--out",
            str(plugins / "out"),
        ],
        path=[plugins, ROOT],
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert summary(plugins)["damped"]["type"] == "damped_ik"


@pytest.mark.parametrize(
    "path, needle",
    [
        ("no_such_module:X", "cannot load controller 'no_such_module:X': ModuleNotFoundError"),
        ("my_controllers:Nope", "cannot load controller 'my_controllers:Nope': AttributeError"),
        ("bad_controllers:NotAController", "is not a subclass of nsa.control.BaseController"),
    ],
)
def test_a_bad_import_path_is_one_line_before_anything_runs(plugins, path, needle):
    proc = bench(plugins, "--controller", path)
    assert proc.returncode == 2
    assert needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (plugins / "out" / "summary.json").exists()


def test_a_gain_the_plugin_does_not_take_is_one_line(plugins):
    proc = bench(
        plugins, "--controller", "my_controllers:DampedIK", "--gain", "K=1,1,1", "--gain", "zeta=1"
    )
    assert proc.returncode == 2 and "zeta" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "cls, needle",
    [
        ("WrongShape", "u of shape (4, 3); expected (4, 2): (points, inputs v, omega)"),
        ("Raises", "RuntimeError: boom"),
        ("NaNs", "no finite u at any of the 4 points"),
        ("Infs", "no finite u at any of the 4 points"),
    ],
)
def test_a_failing_plugin_loses_nothing_of_the_others(plugins, cls, needle):
    proc = bench(plugins, "--controller", f"bad_controllers:{cls}")
    assert proc.returncode == 4, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and needle in errors[0], proc.stderr
    s = summary(plugins)
    label = cls.lower()
    assert s[label]["diverged"] == s[label]["n"] == 4 and needle in s[label]["controller_error"]
    assert s["ikc"]["diverged"] == 0 and "controller_error" not in s["ikc"]
    assert (plugins / "out" / "report.md").exists()
    points = json.loads((plugins / "out" / "points.json").read_text())
    assert points  # written
