"""Sweeps in chunks: the same results whatever the chunking and back end, and resumed to the
same results after a worker died, a chunk raised, or a result file was left half-written.

"Identical" here is bit-identical in what a sweep computes: summary.json's "controllers"
(compared as JSON text), points.json (as bytes) and every trajectory array. The rest of
summary.json (date, machine, command) says how and when it ran and differs legitimately.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_bench

from nsa import bench
from nsa.run import results
from nsa.run.backends import Backend

# A tiny noisy, delayed grid: 9 starts, 0.3 s; the noise makes chunking invariance a test
# of the per-point noise keys, not only of independent simulations.
SWEEP = [
    "unicycle",
    "--grid",
    "--size",
    "3",
    "--horizon",
    "0.3",
    "--noise",
    "x=0.01",
    "--noise",
    "heading=0.5",
    "--control-period",
    "0.004",
    "--delay",
    "0.004",
    "--threads",
    "1",
    "--quiet",
]


def outcome(out):
    """What must not depend on how the sweep ran."""
    controllers = json.dumps(results.read_summary(out)["controllers"], sort_keys=True)
    points = (out / "points.json").read_bytes()
    return controllers, points, results.read_trajectories(out)


def same(a, b):
    assert a[0] == b[0], "summary controllers differ"
    assert a[1] == b[1], "points.json differs"
    assert a[2].keys() == b[2].keys()
    for k in a[2]:
        np.testing.assert_array_equal(a[2][k], b[2][k])


def run(out, *extra):
    return bench.main([*SWEEP, "--out", str(out), *extra])


def run_cli(out, *extra, fault=None):
    return run_bench(*SWEEP, "--out", out, *extra, env={"NSA_FAULT": fault or None})


def manifest(out):
    return {c["id"]: c for c in json.loads((out / "manifest.json").read_text())["chunks"]}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    assert run(out) == 0  # one chunk per controller: the sweep as one batch
    return outcome(out)


def test_chunking_keeps_the_samples_a_memory_bound_sets(tmp_path):
    # --record-mb so small that the memory bound, not the sample count, thins the records:
    # each chunk must thin them as the whole sweep does (sweep.run_block: its Episode
    # samples the steps rollout.sampled_steps gives the whole sweep).
    tight = ["--record-mb", "0.001"]
    assert run(tmp_path / "whole", *tight) == 0
    assert run(tmp_path / "chunks", *tight, "--chunk-size", "2") == 0
    whole = outcome(tmp_path / "whole")
    assert whole[2]["times"].size < 20  # thinned, every 16th of 151 steps or so
    same(outcome(tmp_path / "chunks"), whole)


def test_same_sweep_twice_is_identical(tmp_path, reference):
    assert run(tmp_path / "again") == 0
    same(outcome(tmp_path / "again"), reference)


@pytest.mark.parametrize("size", [1, 3])
def test_chunking_does_not_change_the_results(tmp_path, reference, size):
    assert run(tmp_path, "--chunk-size", str(size)) == 0
    assert len(manifest(tmp_path)) == 2 * -(-9 // size)  # two controllers
    same(outcome(tmp_path), reference)


def test_local_workers_give_the_same_results(tmp_path, reference):
    assert run(tmp_path / "one", "--workers", "1", "--chunk-size", "3") == 0
    assert run(tmp_path / "two", "--workers", "2", "--chunk-size", "3") == 0
    same(outcome(tmp_path / "one"), reference)
    same(outcome(tmp_path / "two"), reference)


def test_dask_local_cluster_gives_the_same_results(tmp_path, reference):
    pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    args = ["--backend", "dask", "--workers", "2", "--chunk-size", "3"]
    assert run(tmp_path, *args) == 0
    same(outcome(tmp_path), reference)


def test_worker_killed_mid_sweep_is_resumed(tmp_path, reference):
    # Here the worker is this process: it dies in the third chunk, with two done.
    died = run_cli(tmp_path, "--chunk-size", "3", fault="nsa.0-3:exit")
    assert died.returncode == 70, died.stderr
    states = {k: c["state"] for k, c in manifest(tmp_path).items()}
    assert states == {"ikc.0-3": "done", "ikc.3-6": "done", "ikc.6-9": "done"} | {
        "nsa.0-3": "pending",
        "nsa.3-6": "pending",
        "nsa.6-9": "pending",
    }
    resumed = run_cli(tmp_path, "--resume", str(tmp_path), "--chunk-size", "3")
    assert resumed.returncode == 0, resumed.stderr
    assert "6 chunks: 3 finished before, 3 run, 0 retried, 0 failed" in resumed.stdout
    same(outcome(tmp_path), reference)


def test_a_killed_sweep_resumes_from_its_folder_alone(tmp_path, reference):
    """`--resume DIR` needs nothing else: the manifest records the first command. An
    option given anyway must be the first run's; how this run executes may change."""
    died = run_cli(tmp_path, "--chunk-size", "3", fault="nsa.3-6:exit")
    assert died.returncode == 70, died.stderr
    again = ["--resume", tmp_path]
    proc = run_bench(*again, "--horizon", "0.2")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "--horizon 0.2 differs from the sweep's first run (0.3)" in proc.stderr
    proc = run_bench(*again, "--workers", "2", "--horizon", "0.3")
    assert proc.returncode == 0, proc.stderr
    assert "6 chunks: 4 finished before, 2 run, 0 retried, 0 failed" in proc.stdout
    same(outcome(tmp_path), reference)


def _alive(pid: int) -> bool:
    """Whether process pid runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_workers_exit_when_their_sweep_is_killed(tmp_path):
    """A sweep killed with SIGKILL (no cleanup runs) leaves no workers simulating on."""
    sweep = subprocess.Popen(
        [sys.executable, "-m", "nsa.bench", *SWEEP, "--horizon", "60", "--workers", "2"]
        + ["--chunk-size", "3", "--out", str(tmp_path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        workers = []
        while len(workers) < 2 and time.monotonic() < deadline:  # spawn: python children
            time.sleep(0.5)
            workers = [
                p for p in _children(sweep.pid) if "python" in Path(f"/proc/{p}/exe").resolve().name
            ]
        assert len(workers) >= 2, "the workers never started"
        time.sleep(2)  # inside their chunks: 60 s of simulation each
        sweep.kill()
        sweep.wait()
        deadline = time.monotonic() + 20
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(_alive(p) for p in workers), "workers outlived their sweep"
    finally:
        sweep.kill()
        for p in _children(sweep.pid):
            os.kill(p, signal.SIGKILL)


def test_worker_killed_in_a_pool_is_retried(tmp_path, reference):
    done = run_cli(tmp_path, "--workers", "2", "--chunk-size", "3", fault="ikc.3-6:exit")
    assert done.returncode == 0, done.stderr
    assert manifest(tmp_path)["ikc.3-6"]["attempts"] == 2
    assert "0 failed" in done.stdout and " 0 retried" not in done.stdout
    same(outcome(tmp_path), reference)


def test_a_pool_broken_before_a_submit_is_replaced(tmp_path, reference, monkeypatch):
    # A worker can die between one wait and the next submit, which then raises
    # BrokenProcessPool. Here it dies before the first submit: the sweep needs a fresh pool.
    made = []
    make = Backend._make

    def broken_first(self):
        pool = make(self)
        if not made:
            pool.submit(os._exit, 1).exception()  # its worker dies: broken for good
        made.append(pool)
        return pool

    monkeypatch.setattr(Backend, "_make", broken_first)
    assert run(tmp_path, "--workers", "2", "--chunk-size", "3") == 0
    assert len(made) == 2
    same(outcome(tmp_path), reference)


def test_chunk_that_raises_is_retried(tmp_path, reference, monkeypatch, capsys):
    monkeypatch.setenv("NSA_FAULT", "nsa.3-6:raise")
    assert run(tmp_path, "--chunk-size", "3") == 0
    assert "6 chunks: 0 finished before, 6 run, 1 retried, 0 failed" in capsys.readouterr().out
    entry = manifest(tmp_path)["nsa.3-6"]
    assert (entry["state"], entry["attempts"]) == ("done", 2)
    same(outcome(tmp_path), reference)


def test_chunk_failing_past_its_retries_is_reported_then_resumed(
    tmp_path, reference, monkeypatch, capsys
):
    monkeypatch.setenv("NSA_FAULT", "nsa.3-6:raise")
    assert run(tmp_path, "--chunk-size", "3", "--retries", "0") == bench.CHUNKS_FAILED
    err = capsys.readouterr().err
    assert "chunk nsa.3-6 failed: RuntimeError: injected fault in chunk nsa.3-6" in err
    entry = manifest(tmp_path)["nsa.3-6"]
    assert (entry["state"], entry["attempts"]) == ("failed", 1)
    summary = results.read_summary(tmp_path)  # the finished controller is written
    assert list(summary["controllers"]) == ["ikc"]
    assert run(tmp_path, "--resume", str(tmp_path)) == 0
    assert "6 chunks: 5 finished before, 1 run" in capsys.readouterr().out
    same(outcome(tmp_path), reference)


def test_half_written_result_files_are_recomputed(tmp_path, reference):
    # A crash while writing: half a temporary file, the process gone.
    crashed = run_cli(tmp_path, "--chunk-size", "3", fault="ikc.6-9:partial")
    assert crashed.returncode == 70, crashed.stderr
    assert len(list((tmp_path / "chunks").glob(".ikc.6-9.npz.*.tmp"))) == 1
    resumed = run_cli(tmp_path, "--resume", str(tmp_path))
    assert resumed.returncode == 0, resumed.stderr
    assert "2 finished before, 4 run" in resumed.stdout
    assert "1 stale temporary files removed" in resumed.stdout
    same(outcome(tmp_path), reference)
    # A finished file cut short afterwards (a bad copy, a full disk): found and rerun.
    path = tmp_path / "chunks" / "nsa.0-3.npz"
    path.write_bytes(path.read_bytes()[:-100])
    resumed = run_cli(tmp_path, "--resume", str(tmp_path))
    assert resumed.returncode == 0, resumed.stderr
    assert "5 finished before, 1 run, 0 retried, 0 failed, 1 unreadable" in resumed.stdout
    same(outcome(tmp_path), reference)


def test_resume_refuses_another_sweeps_folder(tmp_path):
    assert run(tmp_path) == 0
    proc = run_bench(*SWEEP, "--horizon", "0.2", "--resume", tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "--horizon 0.2 differs from the sweep's first run (0.3)" in proc.stderr
