"""One conformance test over every registered system, the way dm_control's suite_test.py
covers every task; and a toy system, written to a temporary folder, that runs through the
conformance test, nsa.bench and nsa.render with no edit to the package."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import run_python
from test_plugins import doc_example

from nsa.benchmark import DEFAULT_TAG, benchmark_files, load_benchmark
from nsa.core.errors import SpecError
from nsa.core.gl import import_mujoco
from nsa.run.rollout import rollout
from nsa.systems import OneData, System, get_system, system_names

mujoco = import_mujoco()
ROOT = Path(__file__).resolve().parents[1]


# J and f against the simulated motion: held inputs, windows of WINDOW steps, the measured
# rate of x against f + J u averaged over the window's ends. Once the actuators track a held
# input (velocity servos in milliseconds, the vehicles' thrust loops in seconds) the measured
# rate comes within 0-4% of f + J u, but for a vehicle started at rest over the ground in a
# current: quadratic drag, whose pull vanishes with the speed through the water, drags it
# into the current as 1 / t (its rate still 13% short after 60 s in 0.05 m/s). A column
# swapped or a sign flipped is off by 25-450% (the input acts alone, so a flipped column
# predicts the opposite motion). MOTION_TOLERANCE sits between, and SUSTAINED windows in
# a row must meet it within the default benchmark's horizon.
WINDOW, SUSTAINED, MOTION_TOLERANCE = 10, 3, 0.15


def _sustained(errors: np.ndarray) -> np.ndarray:
    """Per point, whether the relative errors (windows, B) stay below the tolerance for
    SUSTAINED windows in a row at some time."""
    run, held = np.zeros(errors.shape[1], int), np.zeros(errors.shape[1], bool)
    for row in errors < MOTION_TOLERANCE:
        run = np.where(row, run + 1, 0)
        held |= run >= SUSTAINED
    return held


def check_motion(system: System, bench) -> None:
    """From random starts of the benchmark's box, each input alone held at a random
    10-30% of what the actuators allow there (either sign), the state's rate follows
    f + J u; and the same check fails for J with two columns swapped, or one flipped."""
    m = len(system.input_names)
    B = 2 * m  # every input twice
    x0 = bench.with_overrides(samples=B, seed=3).initial_states(system)
    rng = np.random.default_rng(3)
    u = np.eye(m)[np.arange(B) % m] * rng.choice([-1.0, 1.0], (B, 1))
    batch = mujoco.batch.Batch(system.model, B, nthread=1)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0)
    batch.forward()
    G, c = system.actuator_map(batch)
    lo, hi = np.moveaxis(system.control_range(batch), -1, 0)
    Gu = np.einsum("bij,bj->bi", G, u)
    with np.errstate(divide="ignore", invalid="ignore"):  # the largest s in range
        room = np.where(Gu > 0, (hi - c) / Gu, np.where(Gu < 0, (lo - c) / Gu, np.inf))
    u *= (rng.uniform(0.1, 0.3, B) * room.min(axis=1))[:, None]
    assert np.isfinite(u).all(), "every input must be limited somewhere"
    variants = {  # the system's J, and two mistakes the check must catch
        "J": lambda J: J,
        "J, sign of column 0 flipped": lambda J: np.concatenate([-J[..., :1], J[..., 1:]], -1),
        "J, columns 0 and 1 swapped": lambda J: J[..., [1, 0, *range(2, m)]],
    }
    errors = {k: [] for k in variants}
    angular = np.asarray(system.angular, bool)
    for _ in range(round(bench.horizon / system.dt) // WINDOW):
        a = system.observe(batch)
        xa, Ja, fa = a.x.copy(), a.J.copy(), a.f.copy()
        for _ in range(WINDOW):
            G, c = system.actuator_map(batch)
            lo, hi = np.moveaxis(system.control_range(batch), -1, 0)
            batch.ctrl[:] = np.clip(np.einsum("bij,bj->bi", G, u) + c, lo, hi)
            system.before_step(batch)
            batch.step(stage=system.observe_stage)
        b = system.observe(batch)
        moved = b.x - xa
        moved[:, angular] = (moved[:, angular] + np.pi) % (2 * np.pi) - np.pi
        rate = moved / (WINDOW * system.dt)
        for name, mutate in variants.items():
            pred = 0.5 * (fa + b.f) + 0.5 * np.einsum("bij,bj->bi", mutate(Ja) + mutate(b.J), u)
            errors[name].append(np.linalg.norm(rate - pred, axis=1) / np.linalg.norm(pred, axis=1))
    held = {name: _sustained(np.array(e)) for name, e in errors.items()}
    assert held["J"].all(), f"{system.name}: f + J u misses the motion from {x0[~held['J']]}"
    for name in list(variants)[1:]:
        assert not held[name].all(), f"{system.name}: the check cannot tell {name} from J"


def check_system(cls: type[System]) -> None:
    """What every system must do, checked on the real model."""
    system = cls()
    model = system.model
    n, m = system.n, len(system.input_names)
    assert m < n and len(system.angular) == n and system.measures
    drawing = system.drawing
    assert len(drawing.plane) == 2 and all(0 <= i < n for i in drawing.plane)
    model.body(drawing.trail_body)  # KeyError if the trail body does not exist
    if drawing.camera is not None:
        model.camera(drawing.camera)
    cls.check_model(model)  # the bodies, joints and actuators it names exist

    files = benchmark_files(cls)
    benches = {name: load_benchmark(p) for name, p in files.items()}
    assert sum(DEFAULT_TAG in b.tags for b in benches.values()) == 1, "one default benchmark"
    for b in benches.values():
        assert b.system == cls.name
        b.check(system)

    bench = next(b for b in benches.values() if DEFAULT_TAG in b.tags)
    x0 = bench.with_overrides(size=2).initial_states(system)
    B = len(x0)
    data = [mujoco.MjData(model) for _ in range(B)]
    for d, x in zip(data, x0):
        system.set_state(OneData(d), x[None])
        mujoco.mj_forward(model, d)
        obs = system.observe(OneData(d))
        assert obs.x.shape == (1, n) and obs.J.shape == (1, n, m) and obs.f.shape == (1, n)
        # set_state then observe gives the state back (angles compared wrapped)
        np.testing.assert_allclose(system.error(x[None, :n], obs.x), 0.0, atol=1e-9)
        G, c = system.actuator_map(OneData(d))
        assert G.shape == (1, model.nu, m) and c.shape == (1, model.nu)
        u = np.random.default_rng(0).normal(size=(1, m))
        assert system.actuator_controls(u, OneData(d)).shape == (1, model.nu)

    check_motion(system, bench)

    # a tiny sweep runs, every controller, and its records have one entry per start
    for label, controller in bench.build_controllers().items():
        r = rollout(
            system,
            controller,
            x0,
            bench.target_state(system),
            10 * system.dt,
            bench.tolerances(system),
            sensing=bench.sensing,
            progress=False,
        )
        assert r.records["converged"].shape == (B,), label
        assert r.trajectory.shape[0] == B and r.trajectory.shape[2] == n


@pytest.mark.parametrize("name", system_names())
def test_system_conforms(name):
    check_system(get_system(name))


def test_a_model_without_the_named_elements_is_rejected():
    cls = get_system("unicycle")
    bare = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="b"><joint name="j" type="slide"/><geom size=".1"/>'
        '</body></worldbody><actuator><motor joint="j"/></actuator></mujoco>'
    )
    with pytest.raises(SpecError, match="lacks body chassis"):
        cls(bare)


# A new system is a package of its own: the module, its files in its home, and one
# entry-point line in its pyproject (README, "A system of your own"). This one also
# registers a controller (docs/controllers.md's example) that its benchmark names by type.
TOY_MODULE = """
\"\"\"A toy: a point on three slides, two of them driven.\"\"\"
from pathlib import Path

import numpy as np

from nsa.systems import Drawing, Measure, Observation, System


class Toy(System):
    name = "toy"
    home = Path(__file__).resolve().parent  # models/toy.xml, benchmarks/toy/, results/toy/
    state_names = ("x", "y", "z")
    angular = (False, False, False)
    input_names = ("vx", "vy")
    measures = (Measure("position", (0, 1, 2), "m"),)
    drawing = Drawing("point")
    required = {"joint": ("x", "y", "z"), "actuator": ("vx", "vy")}

    def observe(self, sim):
        x = np.array(sim.qpos[:, :3])
        J = np.zeros((len(x), 3, 2))
        J[:, 0, 0] = J[:, 1, 1] = 1.0
        return Observation(x, J, np.zeros_like(x))

    @property
    def input_map(self):
        return np.eye(2)

    def set_state(self, sim, x0):
        sim.qpos[:, :3] = x0
"""

TOY_MODEL = """
<mujoco model="toy">
  <option timestep="0.01" gravity="0 0 0"/>
  <visual><global offwidth="320" offheight="240"/></visual>
  <worldbody>
    <light pos="0 0 4"/>
    <body name="point">
      <joint name="x" type="slide" axis="1 0 0" damping="1"/>
      <joint name="y" type="slide" axis="0 1 0" damping="1"/>
      <joint name="z" type="slide" axis="0 0 1" damping="1"/>
      <geom type="sphere" size=".1" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="20" ctrlrange="-1 1"/>
    <velocity name="vy" joint="y" kv="20" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""

TOY_BENCHMARK = """
system = "toy"
name = "reach"
description = "IKC reaches the point wherever z starts at the target's"
tags = ["default", "ci"]
ci_size = 2
horizon = 3.0
[target]
x = 0.0
y = 0.0
z = 0.0
[initial]
x = { min = -1.0, max = 1.0, num = 3 }
y = { min = -1.0, max = 1.0, num = 3 }
z = 0.0
[tolerance]
position = 0.05
[controllers.ikc]
K = [1.0, 1.0, 1.0]
kK = 2.0
[controllers.damped]
type = "damped_ik"
K = [1.0, 1.0, 1.0]
kK = 2.0
mu = 0.1
"""

# The per-system tests, as ids carry the system's name (test_systems.py, test_regression.py,
# test_render.py, test_rollout.py, test_suite.py), that the toy must pass once registered.
PER_SYSTEM = {
    "test_system_conforms",
    "test_every_system_has_a_ci_baseline",
    "test_robust_outcomes_and_medians_match_baseline",
    "test_every_system_renders",
    "test_lanes_give_the_outcome_of_one_batch",
    "test_every_system_has_its_tasks",
    "test_the_environment_runs_the_runners_trajectory",
}


def readme_pyproject() -> str:
    """The pyproject of a system's package as the README gives it."""
    text = (ROOT / "README.md").read_text()
    return re.search(r"<!-- example: pyproject.toml.*?-->\n```toml\n(.*?)```", text, re.S).group(1)


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    """The toy's package, built and installed (pip --target) into a folder of its own, as
    a third party's would be: (that folder, the package's home)."""
    source = tmp_path_factory.mktemp("toy_source")
    package = source / "toy_nsa"
    (package / "models").mkdir(parents=True)
    (package / "benchmarks" / "toy").mkdir(parents=True)
    (source / "pyproject.toml").write_text(readme_pyproject())
    (package / "__init__.py").write_text(TOY_MODULE)
    (package / "damped.py").write_text(doc_example())
    (package / "models" / "toy.xml").write_text(TOY_MODEL)
    (package / "benchmarks" / "toy" / "reach.toml").write_text(TOY_BENCHMARK)
    site = tmp_path_factory.mktemp("toy_site")
    proc = run_python(
        "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
        "--target", site, source,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return site, site / "toy_nsa"


def _run(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    gl = {} if "MUJOCO_GL" in os.environ else {"MUJOCO_GL": "egl"}
    return run_python(*args, cwd=cwd, path=[site], env=gl, timeout=600)


def test_a_toy_system_runs_by_its_registered_name_through_bench_and_render(toy, tmp_path):
    site, _ = toy
    proc = _run(site, "-m", "nsa.bench", "toy", "--grid", "--quiet", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("100.0% (9/9)") == 2  # z starts at the target: nothing to avoid
    assert (tmp_path / "out" / "report.md").exists()
    assert (tmp_path / "out" / "trajectories_damped.png").exists()
    proc = _run(
        site, "-m", "nsa.render", "toy", "--controller", "damped", "--horizon", "0.3",
        "--fps", "10", "--width", "64", "--height", "48", "--out", "toy.mp4", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "toy.mp4").stat().st_size > 0
    proc = _run(site, "-m", "nsa.report", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_a_toy_system_registered_by_its_package_passes_every_per_system_test(toy):
    """With the toy's package installed and its CI baseline made as the regression test
    says to, the suite's per-system tests collect it beside the built-in systems, and it
    passes each of them."""
    site, home = toy
    baseline = home / "results" / "toy" / "reach" / "ci"
    proc = _run(
        site, "-m", "nsa.bench", "toy", "--grid", "--size", "2", "--marginal", "4",
        "--out", baseline, "--quiet", cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    proc = _run(
        site, "-m", "pytest", "tests", "-k", "toy and not a_toy", "-rA", "-p", "no:cacheprovider",
        cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-4000:]
    passed = re.findall(r"^PASSED tests/\S+::(\w+)\[(\S*)\]", proc.stdout, re.M)
    assert PER_SYSTEM <= {name for name, ids in passed if "toy" in ids}, proc.stdout[-4000:]
