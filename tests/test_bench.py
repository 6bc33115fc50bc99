"""The command line: a small sweep end to end, and bad input rejected in one line."""

import json
import subprocess
import sys

import pytest

from nsa import bench

SMALL = ["unicycle", "--grid", "--size", "2", "--horizon", "0.2", "--quiet"]


def run_cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "nsa.bench", *args], capture_output=True,
                          text=True, **kwargs)


def test_small_sweep_writes_results(tmp_path):
    out = tmp_path / "run"
    assert bench.main([*SMALL, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert {"system", "grid", "controllers", "versions", "machine"} <= set(summary)
    assert summary["system"] == "unicycle"
    for name in ("ikc", "nsa"):
        s = summary["controllers"][name]
        assert {"converged_fraction", "n", "diverged"} <= set(s)
        assert s["n"] == 4
    points = json.loads((out / "points.json").read_text())
    assert len(points["initial"]) == 4
    assert len(points["controllers"]["nsa"]["converged"]) == 4
    for name in ("trajectories.npz", "report.md", "trajectories_ikc.png",
                 "trajectories_nsa.png"):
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


@pytest.mark.parametrize("args, needle", [
    (["--axis", "x=foo"], "MIN:MAX:NUM"),
    (["--axis", "x=1:-1:5"], "below min"),
    (["--axis", "z=0:1:3"], "unknown grid axis"),
    (["--size", "0"], "at least 1"),
    (["--tol", "position"], "NAME=VALUE"),
    (["--controllers", "pid"], "unknown controllers"),
])
def test_malformed_grid(tmp_path, args, needle):
    _one_line_error(run_cli(*SMALL, *args, "--out", str(tmp_path)), needle)


def test_malformed_grid_file(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('system = "unicycle"\nhorizon = 1.0\n[initial]\nx = "wide"\n')
    _one_line_error(run_cli(*SMALL, "--spec", str(spec), "--out", str(tmp_path)), "bad.toml")
    spec.write_text("system = [unclosed\n")
    _one_line_error(run_cli(*SMALL, "--spec", str(spec), "--out", str(tmp_path)), "TOML")


@pytest.mark.parametrize("horizon", ["0", "-3"])
def test_non_positive_horizon(tmp_path, horizon):
    _one_line_error(run_cli("unicycle", "--grid", "--horizon", horizon, "--out", str(tmp_path)),
                    "horizon")


def test_unwritable_output_directory(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    _one_line_error(run_cli(*SMALL, "--out", str(blocker / "out")), "not writable")


def test_no_grid_flag_says_what_to_do(tmp_path):
    _one_line_error(run_cli("unicycle", "--out", str(tmp_path)), "--grid")
