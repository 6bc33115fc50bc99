"""Parameter sweeps: [model.NAME] fields written per simulation with Batch.expand, gains
swept as labelled settings, results grouped by any swept name."""

import json

import mujoco
import numpy as np
import pytest

from nsa import bench, report
from nsa.benchmark import benchmark_path, load_benchmark
from nsa.outputs import groups
from nsa.run.rollout import rollout
from nsa.systems import get_system
from tests.test_bench import run_cli
from tests.test_scale import outcome, same

WHEEL = """
[model.wheel_speed]
field = "actuator_ctrlrange"
elements = ["left_wheel", "right_wheel"]
scale = { min = 0.25, max = 1.0, num = 2 }
"""


def paper_with(tmp_path, extra: str, name="swept.toml"):
    """The paper benchmark with `extra` TOML appended, as a file of the user's."""
    text = benchmark_path(get_system("unicycle")).read_text() + extra
    path = tmp_path / name
    path.write_text(text)
    return path


def setup(tmp_path, extra=WHEEL, size=2):
    b = load_benchmark(paper_with(tmp_path, extra)).with_overrides(size=size)
    system = b.make_system(get_system("unicycle"))
    b.check(system)
    return b, system


def run(b, system, x0, values, **kw):
    return rollout(
        system,
        b.build_controllers()["nsa"],
        x0,
        b.target_state(system),
        kw.pop("horizon", 3.0),
        b.tolerances(system),
        progress=False,
        nthread=1,
        model_values=values,
        **kw,
    )


def test_a_swept_limit_reaches_each_simulation_and_binds(tmp_path):
    b, system = setup(tmp_path)
    values = b.model_values(system)
    scale = values.values[:, 0]
    assert sorted(set(scale)) == [0.25, 1.0] and len(scale) == 8  # 2 x 2 starts x 2 limits
    batch = mujoco.batch.Batch(system.model, len(scale), nthread=1)
    values.apply(batch)
    expected = scale[:, None, None] * system.model.actuator_ctrlrange[None]
    np.testing.assert_array_equal(batch.expanded("actuator_ctrlrange"), expected)
    np.testing.assert_array_equal(system.control_range(batch), expected)  # what limits use
    # Behaviour: the same start under each limit; the wheels turn (about) no faster.
    x0 = np.repeat(b.initial_states(system)[:1], 2, axis=0)
    two = values.take(np.array([0, len(scale) - 1]))  # scales 0.25 and 1.0
    dofs = [system.model.joint(j).dofadr[0] for j in ("left_wheel", "right_wheel")]
    peak = np.zeros(2)

    def watch(k, batch, diverged):
        peak[:] = np.maximum(peak, np.abs(batch.qvel[:, dofs]).max(axis=1))

    run(b, system, x0, two, observer=watch)
    limit = system.model.actuator_ctrlrange[0, 1]  # 20 rad/s
    # the velocity servo tracks its (limited) command with a finite gain: a little over it
    assert 0.9 * 0.25 * limit < peak[0] <= 1.05 * 0.25 * limit, peak
    assert peak[1] > 0.5 * limit, peak  # the full limit lets it go faster


def test_expanded_parameter_gives_the_run_of_an_edited_model(tmp_path):
    """Batch.expand on the nominal model == one MjModel edited to that value: bit for bit,
    for a field read as is (ctrlrange) and for one MuJoCo derives constants from (a mass,
    followed by set_const)."""
    extra = WHEEL + '\n[model.mass]\nfield = "body_mass"\nelements = ["chassis"]\nvalue = 3.5\n'
    b, system = setup(tmp_path, extra)
    values = b.model_values(system)
    x0 = b.initial_states(system)
    i = len(x0) - 1  # a point with scale 1 ...
    j = 0  # ... and one with 0.25
    together = run(b, system, x0[[j, i]], values.take(np.array([j, i])), lanes=2)
    for k, point in enumerate((j, i)):
        model = b.make_system(get_system("unicycle")).model
        values.apply_to_model(model, point)
        assert model.body("chassis").mass[0] == 3.5
        edited = b.make_system(get_system("unicycle"), model)
        alone = run(b, edited, x0[point : point + 1], None)
        np.testing.assert_array_equal(together.trajectory[k], alone.trajectory[0])
        assert together.records["effort"][k] == alone.records["effort"][0]


def test_lanes_carry_their_own_parameters(tmp_path):
    b, system = setup(tmp_path)
    x0, values = b.initial_states(system), b.model_values(system)
    one = run(b, system, x0, values, lanes=1, horizon=1.0)
    three = run(b, system, x0, values, lanes=3, horizon=1.0)
    np.testing.assert_array_equal(one.trajectory, three.trajectory)
    assert not np.array_equal(one.trajectory[0], one.trajectory[4])  # same start, limits differ


def test_chunking_invariance_with_a_parameter_axis(tmp_path):
    spec = paper_with(tmp_path, WHEEL)
    args = ["unicycle", "--benchmark", str(spec), "--grid", "--size", "2", "--horizon", "0.5"]
    args += ["--threads", "1", "--quiet"]
    assert bench.main([*args, "--out", str(tmp_path / "whole")]) == 0
    assert bench.main([*args, "--out", str(tmp_path / "ones"), "--chunk-size", "1"]) == 0
    same(outcome(tmp_path / "ones"), outcome(tmp_path / "whole"))
    summary = json.loads((tmp_path / "whole" / "summary.json").read_text())
    assert summary["controllers"]["nsa"]["n"] == 8


def test_results_group_by_a_model_parameter_and_by_a_gain(tmp_path, capsys):
    spec = paper_with(tmp_path, WHEEL)
    text = spec.read_text().replace("kN = 2.1", "kN = { min = 1.0, max = 2.0, num = 2 }")
    spec.write_text(text)
    out = tmp_path / "run"
    args = ["unicycle", "--benchmark", str(spec), "--grid", "--size", "2", "--horizon", "3"]
    assert bench.main([*args, "--threads", "1", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["controllers"]) == ["ikc", "nsa_kN1", "nsa_kN2"]
    assert summary["controllers"]["nsa_kN1"]["gains"]["kN"] == 1.0
    capsys.readouterr()
    assert report.main([str(out), "--by", "wheel_speed"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == "| wheel_speed | ikc | nsa_kN1 | nsa_kN2 |"
    assert [r.split(" |")[0] for r in rows[2:4]] == ["| 0.25", "| 1"]
    assert (out / "convergence_by_wheel_speed.png").stat().st_size > 0
    assert report.main([str(out), "--by", "kN"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == "| kN | nsa |" and len(rows) == 2 + 2 + 1  # two values, the path
    assert report.main([str(out), "--by", "nothing"]) == 2


def test_results_group_by_two_axes_as_by_one(tmp_path, capsys):
    """--by A,B: the rate per pair of values of two grid axes, which, summed over the
    first axis with its counts, is the rate per value of the second (--by B)."""
    out = tmp_path / "run"
    args = ["unicycle", "--benchmark", str(paper_with(tmp_path, WHEEL)), "--grid", "--size", "2"]
    args += ["--horizon", "20", "--controllers", "nsa", "--threads", "1", "--quiet"]
    assert bench.main([*args, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    v1, v2, rates, counts = groups.convergence_by_pair(out, summary, ["x", "wheel_speed"])["nsa"]
    values, by_wheel, _, _ = groups.convergence_by(out, summary, "wheel_speed")["nsa"]
    assert list(v1) == [-2.0, 2.0] and list(v2) == list(values) == [0.25, 1.0]
    assert counts.sum() == summary["controllers"]["nsa"]["n"] == 8
    np.testing.assert_allclose((rates * counts).sum(axis=0) / counts.sum(axis=0), by_wheel)
    assert 0 < rates.mean() < 1  # a mix: the comparison is not of zeros alone
    capsys.readouterr()
    assert report.main([str(out), "--by", "x,wheel_speed"]) == 0
    assert "| x \\ wheel_speed | 0.25 | 1 |" in capsys.readouterr().out
    assert (out / "by_x_wheel_speed.md").is_file()
    assert (out / "convergence_by_x_wheel_speed.png").stat().st_size > 0
    for bad in ("x,x", "x,heading", "x,y,wheel_speed"):  # heading is not swept here
        assert report.main([str(out), "--by", bad]) == 2


@pytest.mark.parametrize(
    "table, message",
    [
        ('field = "actuator_ctrlrang"\nscale = 0.5', "MjModel has no field 'actuator_ctrlrang'"),
        ('field = "actuator_ctrlrange"\nelements = ["no"]\nscale = 0.5', "no actuator no"),
        ('field = "actuator_ctrlrange"\nscale = -1.0', "a scale must be positive"),
        ('field = "actuator_ctrlrange"\ncolumn = 2\nscale = 0.5', "has 2 columns"),
        ('field = "actuator_ctrlrange"\nscale = 0.5\nvalue = 1.0', "exactly one of scale or value"),
        ('field = "actuator_trnid"\nvalue = 1.0', "not a real-valued field"),
        ('field = "geom_size"\nscale = 2.0', "cannot be swept"),
        ('field = "opt.timestep"\nscale = 2.0', "cannot be swept"),
        ('field = "body_mass"\nvalue = nan', "must be finite"),
        ('field = "opt.density"\ncolumn = 0\nvalue = 1.0', "is one number"),
        ('field = "opt.wind"\nelements = ["x"]\nvalue = 1.0', "has no named elements"),
        ('field = "x"\nvalue = 1.0', "MjModel has no field 'x'"),
    ],
)
def test_bad_model_parameters_are_one_line_errors(tmp_path, table, message):
    spec = paper_with(tmp_path, f"\n[model.p]\n{table}\n")
    proc = run_cli("unicycle", "--benchmark", str(spec), "--grid", "--size", "2", "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
