"""Rendering: real MuJoCo, real OpenGL (EGL; Mesa's software GL on a CPU-only machine).

The CLI runs as a subprocess, so that the OpenGL back end is chosen from a clean
environment and not by whatever imported mujoco first in this test process.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import run_python

from nsa.systems import get_system, system_names

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str, gl: str | None = "egl", timeout: float = 120):
    """python ARGS from the repository's root, with MUJOCO_GL=gl (None: unset)."""
    return run_python(*args, cwd=ROOT, env={"MUJOCO_GL": gl}, timeout=timeout)


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """0.5 s of IKC beside NSA at 10 fps in two 64x48 panels: frames at t = 0, 0.1 .. 0.5.
    MUJOCO_GL unset: EGL is the default."""
    out = tmp_path_factory.mktemp("render") / "clip.mp4"
    proc = run(
        "-m",
        "nsa.render",
        "unicycle",
        "--side-by-side",
        "--horizon",
        "0.5",
        "--fps",
        "10",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        str(out),
        gl=None,
    )
    return out, proc


def test_clip_is_written(clip):
    out, proc = clip
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 0
    assert "6 frames, 128x48" in proc.stdout


def test_clip_decodes_with_the_right_frames(clip):
    from nsa.outputs import video

    out, proc = clip
    assert proc.returncode == 0, proc.stderr
    frames = video.read(out)
    assert frames.shape == (6, 48, 128, 3)
    assert all(f.std() > 10 for f in frames), "a frame is blank"
    # Below the caption only the scene changes: the robots move and their paths grow.
    scene = frames[:, 24:].astype(float)
    assert np.abs(scene[-1] - scene[0]).mean() > 0.5
    assert np.abs(scene[1:] - scene[:-1]).mean(axis=(1, 2, 3)).min() > 0.05


def test_a_bad_gl_back_end_is_reported_not_raised(tmp_path):
    proc = run(
        "-m",
        "nsa.render",
        "unicycle",
        "--controller",
        "nsa",
        "--horizon",
        "0.1",
        "--out",
        str(tmp_path / "x.mp4"),
        gl="bogus",
    )
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr
    assert all(b in proc.stderr for b in ("egl", "osmesa", "glfw"))
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["nosuchsystem", "--controller", "nsa"],
        ["unicycle", "--controller", "nsa", "--x0", "1,2"],
        ["unicycle", "--controller", "nsa", "--x0=a,b,c"],
        ["unicycle", "--controller", "nosuch"],
        ["unicycle", "--controller", "nsa", "--width", "63"],
        ["unicycle"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, capsys):
    from nsa.render import main  # in process, for speed: bad input never reaches OpenGL

    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nsa.render: error: "), lines


def test_a_sweep_needs_no_gl(tmp_path):
    proc = run(
        "-m",
        "nsa.bench",
        "unicycle",
        "--grid",
        "--size",
        "2",
        "--horizon",
        "0.1",
        "--quiet",
        "--out",
        str(tmp_path),
        gl="bogus",
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "summary.json").exists()


def test_bench_render_after_the_sweep(tmp_path):
    proc = run(
        "-m",
        "nsa.bench",
        "unicycle",
        "--grid",
        "--size",
        "2",
        "--horizon",
        "0.2",
        "--quiet",
        "--render",
        "1",
        "--out",
        str(tmp_path),
        gl=None,
    )
    assert proc.returncode == 0, proc.stderr
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0
    assert (tmp_path / "videos" / "index.md").exists()


def test_a_rendering_failure_keeps_the_sweep(tmp_path):
    proc = run(
        "-m",
        "nsa.bench",
        "unicycle",
        "--grid",
        "--size",
        "2",
        "--horizon",
        "0.2",
        "--quiet",
        "--render",
        "1",
        "--out",
        str(tmp_path),
        gl="bogus",
    )
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr and "results kept" in proc.stderr
    assert (tmp_path / "summary.json").exists() and (tmp_path / "points.json").exists()


@pytest.mark.parametrize("system", system_names())
def test_every_system_renders(system, tmp_path):
    """Each registered system renders through EGL with its own camera: 0.2 s at 10 fps of
    its default benchmark's default start, every frame drawn (not blank)."""
    from nsa.benchmark import default_benchmark
    from nsa.outputs import video

    label = list(default_benchmark(get_system(system)).controllers)[-1]  # NSA or NSA-QP
    out = tmp_path / f"{system}.mp4"
    proc = run(
        "-m", "nsa.render", system, "--controller", label, "--horizon", "0.2", "--fps", "10",
        "--width", "48", "--height", "32", "--out", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    frames = video.read(out)
    assert len(frames) == 3 and all(f.std() > 5 for f in frames), "a frame is blank"
