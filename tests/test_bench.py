"""The command line: a small sweep end to end, and bad input rejected in one line."""

import json

import numpy as np
import pytest
from conftest import run_bench

from nsa import bench
from nsa.benchmark import benchmark_path
from nsa.report import MAX_DRAWN_RUNS, drawn_runs
from nsa.systems import get_system

TINY = ["unicycle", "--grid", "--size", "2", "--quiet"]
SMALL = [*TINY, "--horizon", "0.2"]


run_cli = run_bench


def test_small_sweep_writes_results(tmp_path):
    out = tmp_path / "run"
    assert bench.main([*SMALL, "--out", str(out)]) == 0
    strict = dict(parse_constant=lambda c: pytest.fail(f"{c} is not JSON"))
    summary = json.loads((out / "summary.json").read_text(), **strict)
    assert {"system", "grid", "controllers", "versions", "machine"} <= set(summary)
    assert summary["system"] == "unicycle"
    assert summary["command"] == "python -m nsa.bench " + " ".join([*SMALL, "--out", str(out)])
    for name in ("ikc", "nsa"):
        s = summary["controllers"][name]
        assert {"converged_fraction", "n", "diverged"} <= set(s)
        assert s["n"] == 4
    points = json.loads((out / "points.json").read_text(), **strict)
    assert len(points["initial"]) == 4
    assert len(points["controllers"]["nsa"]["converged"]) == 4
    for name in ("trajectories.npz", "report.md", "trajectories_ikc.png", "trajectories_nsa.png"):
        assert (out / name).stat().st_size > 0


def _one_line_error(proc, *needles):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0]


def test_unknown_system_lists_known_ones(tmp_path):
    _one_line_error(run_cli("bicycle", "--grid", "--out", str(tmp_path)), "bicycle", "unicycle")


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--axis", "x=foo"], "MIN:MAX:NUM"),
        (["--axis", "x=1:-1:5"], "below min"),
        (["--axis", "z=0:1:3"], "unknown grid axis"),
        (["--size", "0"], "at least 1"),
        (["--tol", "position"], "NAME=VALUE"),
        (["--controllers", "pid"], "unknown controllers"),
    ],
)
def test_malformed_grid(tmp_path, args, needle):
    _one_line_error(run_cli(*SMALL, *args, "--out", str(tmp_path)), needle)


GOOD = benchmark_path(get_system("unicycle")).read_text()


@pytest.mark.parametrize(
    "edit, needle",
    [
        (("x = { min = -2.0, max = 2.0, num = 15 }", 'x = "wide"'), "grid component x"),
        (("x = { min = -2.0, max = 2.0, num = 15 }", "x = { min = -2.0, num = 15 }"), "min, max"),
        (('system = "unicycle"', 'system = "unicycle"\nsamples = 2.5'), "whole number"),
        (("kN = 2.1", "kN = -1.0"), "kN"),
        (("kN = 2.1", 'kN = "fast"'), "nsa: kN must be a number, got 'fast'"),
        (("kK = 0.35", "kK = inf"), "finite"),
        (("heading = 60.0", "heading = nan"), "target must be finite"),
        (("position = 0.01", "position = inf"), "tolerance position"),
        (("horizon = 30.0", "horizon = inf"), "horizon"),
        (("[controllers.ikc]", "[controllers.pid]"), "controller pid: unknown controller 'pid'"),
        (
            ("[controllers.ikc]", '[controllers.ikc2]\ntype = "pid"'),
            "controller ikc2: unknown controller 'pid'",
        ),
        (
            ("K = [1.0, 1.0, 1.0]\nkK = 0.35\nkN", "K = [1.0, 1.0]\nkK = 0.35\nkN"),
            "controller nsa: K has 2 gains, the state 3 components",
        ),
        (
            ("kK = 0.35\n", "kK = 0.35\nkX = 1.0\n"),
            "controller ikc: unknown key 'kX'; did you mean 'kK'?",
        ),
        (('tags = ["default", "paper", "ci"]', 'tags = "default"'), "tags must be a list"),
        (("ci_size = 5", "ci_size = 0"), "ci_size must be at least 1"),
        (("[target]", "[sensing]\ndelay = 0.001\n\n[target]"), "whole number of physics steps"),
        (("[target]", "[sensing]\nlag = 1\n\n[target]"), "[sensing]: unknown key 'lag'"),
        (("[target]", "[limits]\nleft_wheel = [5.0, -5.0]\n\n[target]"), "needs lo < hi"),
        (("[target]", "[limits]\nleft_wheel = [nan, 5.0]\n\n[target]"), "needs lo < hi"),
        (("[target]", "[limits]\nleft_wheel = 3\n\n[target]"), "must be [lo, hi]"),
        (("[target]", "[limits]\nwheel = [-1.0, 1.0]\n\n[target]"), "no actuator 'wheel'"),
        (("[target]", "[limits]\nscale = -1\n\n[target]"), "scale must be a positive"),
        (("[target]", "[joint_ranges]\nleft_wheel = [5.0, -5.0]\n\n[target]"), "needs lo < hi"),
        (("[target]", "[joint_ranges]\nwheel = [-1.0, 1.0]\n\n[target]"), "no joint 'wheel'"),
        (("[target]", "[joint_ranges]\ncaster = [-1.0, 1.0]\n\n[target]"), "neither a hinge"),
        (("[target]", "[joint_range]\nleft_wheel = [-1, 1]\n\n[target]"), "'joint_ranges'?"),
        (("kK = 0.35\n", 'kK = 0.35\nlimiting = "squash"\n'), "limiting must be one of"),
        (("[target]", "[goal]"), "unknown key 'goal'"),
        # misspelt keys and tables are refused with the nearest valid name, never ignored
        (("horizon = 30.0", "horizn = 5.0"), "unknown key 'horizn'; did you mean 'horizon'?"),
        (("[target]", "[limit]\nscale = 0.5\n\n[target]"), "did you mean 'limits'?"),
        (("heading = 60.0", "headng = 60.0"), "target: unknown key 'headng'; did you mean"),
        (("position = 0.01", "positon = 0.01"), "tolerance: unknown key 'positon'"),
        (("heading = 90.0", "headin = 90.0"), "grid [initial]: unknown key 'headin'"),
        (("max = 2.0, num = 15 }", "max = 2.0, num = 15, step = 1 }"), "grid axis x: unknown key"),
        (("heading = 60.0", "heading = 60.0\nz = 1.0"), "target: unknown key 'z'"),
        # counts are whole numbers, bounds ordered and finite, each said as such
        (
            ("max = 2.0, num = 15 }", "max = 2.0, num = 2.7 }"),
            "num must be a whole number, got 2.7",
        ),
        (("x = { min = -2.0, max = 2.0", "x = { min = 3.0, max = 2.0"), "grid axis x: axis max"),
        (("x = { min = -2.0, max = 2.0", "x = { min = nan, max = 2.0"), "must be finite"),
        (
            ("x = { min = -2.0, max = 2.0", 'x = { min = "a", max = 2.0'),
            "min and max must be numbers",
        ),
    ],
)
def test_malformed_grid_file(tmp_path, edit, needle):
    assert edit[0] in GOOD
    spec = tmp_path / "bad.toml"
    spec.write_text(GOOD.replace(*edit, 1))
    _one_line_error(run_cli(*TINY, "--benchmark", str(spec), "--out", str(tmp_path)), needle)


@pytest.mark.parametrize(
    "content, needle", [("system = [unclosed\n", "TOML"), (None, "cannot read")]
)
def test_unreadable_grid_file(tmp_path, content, needle):
    spec = tmp_path / "bad.toml"
    if content is None:
        spec.mkdir()  # a folder where a file should be
    else:
        spec.write_text(content)
    _one_line_error(run_cli(*SMALL, "--benchmark", str(spec), "--out", str(tmp_path)), needle)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--threads", "-1"], "--threads"),
        (["--record-mb", "0"], "--record-mb"),
        (["--record-mb", "nan"], "--record-mb"),
        (["--samples", "0"], "samples"),
        (["--samples", "3", "--seed", "-1"], "seed"),
        (["--render", "-2"], "--render"),
        (["--size", "abc"], "invalid int"),
        (["--control-period", "0.003"], "whole number of physics steps"),
        (["--delay", "-0.01"], "delay must be non-negative"),
        (["--noise", "z=1"], "unknown state components z"),
        (["--noise", "x=abc"], "not a number"),
    ],
)
def test_bad_run_options(tmp_path, args, needle):
    _one_line_error(run_cli(*SMALL, *args, "--out", str(tmp_path)), needle)


@pytest.mark.parametrize(
    "args",
    [
        ["--size", "100000"],  # 10^10 starts: the lattice alone would be a MemoryError
        ["--samples", str(10**12)],
        ["--axis", "x=-2:2:1000000", "--axis", "y=-2:2:1000000"],
    ],
)
def test_a_sweep_too_big_for_the_machine_is_refused_before_anything_is_built(tmp_path, args):
    proc = run_cli("unicycle", "--grid", *args, "--out", str(tmp_path), timeout=60)
    _one_line_error(proc, "initial states", "GB", "this machine has")


def test_an_unreachable_dask_scheduler_is_one_line_within_seconds(tmp_path):
    pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    proc = run_cli(
        *SMALL,
        "--backend",
        "dask",
        "--scheduler",
        "tcp://127.0.0.1:1",
        "--out",
        str(tmp_path),
        timeout=25,  # Dask alone waits 30 s, then prints a traceback
    )
    _one_line_error(proc, "--scheduler tcp://127.0.0.1:1", "no Dask scheduler answers")


@pytest.mark.parametrize("horizon", ["0", "-3", "inf", "nan"])
def test_non_positive_horizon(tmp_path, horizon):
    _one_line_error(
        run_cli("unicycle", "--grid", "--horizon", horizon, "--out", str(tmp_path)), "horizon"
    )


def test_unwritable_output_directory(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    _one_line_error(run_cli(*SMALL, "--out", str(blocker / "out")), "not writable")


def test_list_benchmarks_and_version():
    proc = run_cli("unicycle", "--list")
    assert proc.returncode == 0, proc.stderr
    names = [line.split()[0] for line in proc.stdout.splitlines()]
    assert {"paper", "full_state"} <= set(names)
    assert "paper (default)" in proc.stdout
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("nsa ")


def test_unknown_benchmark_lists_the_known_ones(tmp_path):
    _one_line_error(
        run_cli(*SMALL, "--benchmark", "nosuch", "--out", str(tmp_path)),
        "no benchmark 'nosuch'",
        "paper",
    )


def test_the_old_spec_option_still_names_a_file_and_says_its_new_name(tmp_path, capsys):
    """--spec FILE, the old name of --benchmark FILE, runs the same file with a deprecation
    line; with --benchmark too it is one error."""
    own = tmp_path / "mine.toml"
    own.write_text(GOOD)
    out = tmp_path / "run"
    assert bench.main([*SMALL, "--spec", str(own), "--out", str(out)]) == 0
    assert "--spec FILE is deprecated; give --benchmark FILE" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["provenance"]["benchmark_file"] == "mine.toml"
    proc = run_cli(*SMALL, "--spec", str(own), "--benchmark", "paper")
    _one_line_error(proc, "give --benchmark FILE alone")


def test_labelled_settings_of_one_controller_run_side_by_side(tmp_path):
    """[controllers.LABEL] with a type: two NSA settings in one run, keyed by label."""
    spec = tmp_path / "two.toml"
    spec.write_text(
        GOOD + '\n[controllers.nsa_fast]\ntype = "nsa"\nK = [1.0, 1.0, 1.0]\nkK = 0.5\nkN = 3.0\n'
    )
    out = tmp_path / "run"
    assert bench.main([*SMALL, "--benchmark", str(spec), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["controllers"]) == ["ikc", "nsa", "nsa_fast"]
    fast, slow = summary["controllers"]["nsa_fast"], summary["controllers"]["nsa"]
    assert fast["type"] == slow["type"] == "nsa"
    assert fast["gains"]["kK"] == 0.5 and slow["gains"]["kK"] == 0.35
    assert fast["effort"]["median"] != slow["effort"]["median"]
    assert (out / "trajectories_nsa_fast.png").stat().st_size > 0


@pytest.fixture
def model_copy(tmp_path):
    """The package's models, copied to a folder of the user's (includes and all)."""
    import shutil

    from nsa.core import resources

    shutil.copytree(resources.home() / "models", tmp_path / "models")
    return tmp_path / "models"


def test_a_users_model_runs_from_another_folder(model_copy, tmp_path):
    """--model swaps the MJCF: half the wheel-speed limit changes the run's numbers."""
    mine = model_copy / "slow.xml"
    mine.write_text(
        (model_copy / "unicycle.xml")
        .read_text()
        .replace('ctrlrange="-20 20"', 'ctrlrange="-10 10"')
    )
    out_own, out_mine = tmp_path / "own", tmp_path / "mine"
    assert bench.main([*SMALL, "--out", str(out_own)]) == 0
    proc = run_cli(*SMALL, "--model", str(mine), "--out", str(out_mine), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    own = json.loads((out_own / "summary.json").read_text())
    theirs = json.loads((out_mine / "summary.json").read_text())
    assert theirs["provenance"]["model_file"] == "slow.xml"
    assert theirs["provenance"]["model_sha256"] != own["provenance"]["model_sha256"]
    assert (
        theirs["controllers"]["nsa"]["effort"]["median"]
        != own["controllers"]["nsa"]["effort"]["median"]
    )


@pytest.mark.parametrize(
    "edit, needle",
    [
        (
            ('class="motor" joint="left_wheel"', 'class="motor" joint="right_wheel"'),
            "must drive the joints left_wheel and right_wheel, one each",
        ),
        (('<body name="chassis"', '<body name="base"'), "lacks body chassis"),
        (("</mujoco>", "<mujoco>"), "cannot load model"),
    ],
)
def test_a_model_that_does_not_fit_is_rejected(model_copy, tmp_path, edit, needle):
    mine = model_copy / "bad.xml"
    text = (model_copy / "unicycle.xml").read_text()
    assert edit[0] in text
    mine.write_text(text.replace(*edit))
    _one_line_error(run_cli(*SMALL, "--model", str(mine), "--out", str(tmp_path)), needle)


def test_a_missing_model_file_is_one_line(tmp_path):
    _one_line_error(
        run_cli(*SMALL, "--model", str(tmp_path / "none.xml"), "--out", str(tmp_path)),
        "cannot load model",
    )


def test_no_grid_flag_says_what_to_do(tmp_path):
    _one_line_error(run_cli("unicycle", "--out", str(tmp_path)), "--grid")


def test_trajectory_figures_draw_a_bounded_subset_of_big_sweeps():
    """A figure of 10^5 paths is a blot and costs more memory than the sweep: at most
    MAX_DRAWN_RUNS are drawn, evenly spaced, ends included; small sweeps draw every run."""
    np.testing.assert_array_equal(drawn_runs(300), np.arange(300))
    big = drawn_runs(100_000)
    assert len(big) == MAX_DRAWN_RUNS and big[0] == 0 and big[-1] == 99_999
    assert np.ptp(np.diff(big)) <= 1  # evenly spaced
