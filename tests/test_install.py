"""The package installed like a library: a built wheel, and an editable install, each in a
fresh virtual environment, run a tiny sweep and a tiny render from a folder outside the
checkout. The environments borrow this one's dependencies (a .pth line), so nothing is
downloaded; nsa itself comes only from the install under test."""

from __future__ import annotations

import os
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _sh(*args, cwd=None, env=None, timeout=300) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, f"{args}: {proc.stdout}\n{proc.stderr}"
    return proc


def _venv(where: Path) -> Path:
    """A fresh venv whose python sees this environment's packages, but not its nsa."""
    _sh(sys.executable, "-m", "venv", "--without-pip", where)
    python = where / "bin" / "python"
    purelib = _sh(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])")
    # A path line in a .pth adds the folder, without running the .pth files in it: the
    # editable install of this checkout that lives there is not picked up.
    ours = sysconfig.get_paths()["purelib"]
    Path(purelib.stdout.strip(), "borrowed.pth").write_text(
        "\n".join([ours, *site.getsitepackages()]) + "\n"
    )
    return python


def _pip(python: Path, *args) -> None:
    _sh(
        sys.executable,
        "-m",
        "pip",
        "--python",
        python,
        "install",
        "--quiet",
        "--no-deps",
        "--no-build-isolation",
        *args,
        timeout=600,
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    _sh(
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--quiet",
        "--no-deps",
        "--no-build-isolation",
        "-w",
        out,
        ROOT,
        timeout=600,
    )
    (path,) = out.glob("nsa-*.whl")
    return path


def _use_from_elsewhere(python: Path, work: Path, expect_inside: Path, fresh: bool) -> None:
    """`fresh`: the install's sources are new to numba's cache (a wheel), so that its first
    run compiles; an editable install shares the checkout's cache with the tests."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MUJOCO_GL"] = "egl"
    where = _sh(
        python,
        "-c",
        "import nsa, nsa.core.resources as r; print(nsa.__file__); print(r.home() / 'models')",
        cwd=work,
        env=env,
    ).stdout.split()
    assert Path(where[0]).resolve().is_relative_to(expect_inside.resolve()), where
    assert Path(where[1], "unicycle.xml").is_file()
    version = _sh(python, "-m", "nsa.bench", "--version", cwd=work, env=env).stdout
    assert version.strip() == "nsa 0.1.0"
    sweep = [python, "-m", "nsa.bench", "unicycle", "--grid", "--size", "2", "--horizon", "0.1"]
    first = _sh(*sweep, "--quiet", cwd=work, env=env).stderr
    assert (work / "runs" / "unicycle" / "paper" / "summary.json").is_file()
    # The first run after the install compiles the kernels and says so, with the time it
    # took; the second loads them from the cache (nsa.core.compiled) and says nothing of it.
    if fresh:
        assert "nsa: compiling" in first and "nsa: compiled in" in first, first
    second = _sh(*sweep, "--quiet", "--out", work / "again", cwd=work, env=env).stderr
    assert "compil" not in second, second
    _sh(
        python,
        "-m",
        "nsa.render",
        "unicycle",
        "--controller",
        "nsa",
        "--horizon",
        "0.2",
        "--fps",
        "10",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        "clip.mp4",
        cwd=work,
        env=env,
    )
    assert (work / "clip.mp4").stat().st_size > 0


def test_wheel_carries_models_and_benchmarks_and_runs_anywhere(wheel, tmp_path):
    python = _venv(tmp_path / "venv")
    _pip(python, wheel)
    work = tmp_path / "elsewhere"
    work.mkdir()
    _use_from_elsewhere(python, work, tmp_path / "venv", fresh=True)


def test_editable_install_runs_anywhere(tmp_path):
    python = _venv(tmp_path / "venv")
    _pip(python, "-e", ROOT)
    work = tmp_path / "elsewhere"
    work.mkdir()
    _use_from_elsewhere(python, work, ROOT, fresh=False)
