"""The speed script runs and reports every number; its timings are never asserted."""

import json
import math
from pathlib import Path

from conftest import run_python

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {
    "bare_batch_1",
    "bare_batch_all",
    "batch_per_step_1",
    "batch_per_step_all",
    "closed_loop_1",
    "closed_loop_all",
    "closed_loop_all_one_batch",
    "closed_loop_all_lanes",
    "closed_loop_physics_1",
    "mj_step_1",
    "naive_1",
}
RATIOS = {
    "closed_loop_over_bare_batch_1",
    "closed_loop_over_bare_batch_all",
    "one_batch_over_bare_batch_all",
    "lanes_over_bare_batch_all",
    "closed_loop_over_batch_per_step_1",
    "closed_loop_over_batch_per_step_all",
    "closed_loop_physics_over_batch_per_step_1",
    "closed_loop_1_over_mj_step",
    "bare_batch_1_over_mj_step",
    "threads_speedup_bare_batch",
    "threads_speedup_closed_loop",
    "threads_speedup_one_batch",
    "naive_over_closed_loop_1",
}
KEYS = {
    "system",
    "benchmark",
    "controller",
    "points",
    "steps",
    "horizon",
    "repeats",
    "threads",
    "default_lanes",
    "naive_points",
    "naive_steps",
    "us_per_step",
    "ratios",
    "bare_mismatch",
    "memory_points",
    "peak_mb",
}


COMPARE_VARIANTS = {"compare_1", "compare_all"}
COMPARE_RATIOS = {
    "compare_over_closed_loop_1",
    "compare_over_closed_loop_all",
    "compare_over_bare_batch_1",
    "compare_over_bare_batch_all",
}


def _run(*extra):
    proc = run_python(
        ROOT / "speed" / "bench_rollout.py",
        *["--horizon", "0.02", "--repeats", "2", "--points", "8", *extra],
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_speed_script_compares_a_second_controller_and_measures_memory():
    report = _run("--benchmark", "tight_limits", "--compare", "nsa_qp", "--memory-points", "16")
    assert set(report["us_per_step"]) == VARIANTS | COMPARE_VARIANTS
    assert set(report["ratios"]) == RATIOS | COMPARE_RATIOS
    assert report["memory_points"] == 16 and report["peak_mb"] > 0


def test_speed_script_prints_every_number(tmp_path):
    report = _run("--no-memory", "--json", str(tmp_path / "rollout_unicycle.json"))
    assert json.loads((tmp_path / "rollout_unicycle.json").read_text()) == report
    proc = run_python(ROOT / "speed" / "table.py", tmp_path / "rollout_unicycle.json")
    assert proc.returncode == 0, proc.stderr
    table = proc.stdout
    assert table.count("\n") == 3 and "| unicycle (nsa, 0.02 s) |" in table
    assert set(report) == KEYS
    assert report["points"] == 8 and report["steps"] == 10 and report["repeats"] == 2
    assert report["default_lanes"] == 1  # 8 starts: too few for two lanes of 64
    assert set(report["us_per_step"]) == VARIANTS and set(report["ratios"]) == RATIOS
    for stats in [*report["us_per_step"].values(), *report["ratios"].values()]:
        assert set(stats) == {"median", "min", "max"}
        assert all(math.isfinite(v) and v > 0 for v in stats.values())
        assert stats["min"] <= stats["median"] <= stats["max"]
    # Bare Batch and bare mj_step start from the same states with the same controls.
    assert report["bare_mismatch"] < 1e-9
    assert report["peak_mb"] is None and report["memory_points"] is None


# speed/bench_job.py on threads 1 and 2 of the unicycle (controllers ikc, nsa): what each
# round times, the ratios, and what a tree's row and the report hold.
JOB_THREADS = (1, 2)
JOB_VARIANTS = {"imports"} | {
    f"{kind}_{T}"
    for kind in (
        "job_wall",
        "job_cpu",
        "rollout",
        "replay",
        *(f"{k}_{c}" for k in ("rollout", "replay") for c in ("ikc", "nsa")),
    )
    for T in JOB_THREADS
}
JOB_RATIOS = {
    "job_over_replay_1",
    "job_over_replay_2",
    "rollout_over_replay_1",
    "rollout_over_replay_2",
    "job_1_over_2",
}
JOB_ROW_KEYS = {
    "setup",
    "lanes",
    "mismatch",
    "rounds",
    "times",
    "ratios",
    "breakdown",
    "ratios_to_first",
}
JOB_KEYS = {"repeats", "threads", "systems", "commits"}


def test_the_whole_job_script_times_the_job_against_its_replay(tmp_path):
    """speed/bench_job.py on this tree (a warm-up, then one round), 4 random starts: every
    number it reports is there and finite, the ratio of the first tree to itself is 1, and
    the replay of the recorded commands ends where the closed loops ended, exactly."""
    out = tmp_path / "job.json"
    proc = run_python(
        *[ROOT / "speed" / "bench_job.py", "--tree", ROOT, "--repeats", "1"],
        *["--threads", "1", "2", "--json", out, "--horizon", "0.02", "--points", "4"],
        cwd=tmp_path,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert set(report) == JOB_KEYS and report["repeats"] == 1
    job = report["systems"]["unicycle"]
    assert job["command"] == "unicycle --grid --horizon 0.02 --samples 4 --seed 0".split()
    (first, row), *_ = job["trees"].items()
    assert report["commits"][first]
    assert set(row) == JOB_ROW_KEYS
    assert row["setup"]["points"] == 4 and row["setup"]["steps"] == 10
    assert row["setup"]["replayed_steps"] == {"ikc": 10, "nsa": 10}
    assert row["mismatch"] == 0.0
    assert set(row["rounds"]) == set(row["times"]) == JOB_VARIANTS
    assert set(row["ratios"]) == JOB_RATIOS
    assert set(row["breakdown"]) == {"1", "2"}
    for stats in [*row["times"].values(), *row["ratios"].values()]:
        assert set(stats) == {"median", "min", "max"}
        assert all(math.isfinite(v) and v > 0 for v in stats.values())
    assert all(r["median"] == 1.0 for r in row["ratios_to_first"].values())
    assert "whole / replay" in proc.stdout and "closed loops" in proc.stdout


def test_the_loop_parts_script_splits_the_closed_loop(tmp_path):
    """speed/loop_parts.py on this tree, 4 random starts: per controller, physics, law and
    bookkeeping are each positive and add up to the closed loop, and replay is timed."""
    out = tmp_path / "parts.json"
    proc = run_python(
        *[ROOT / "speed" / "loop_parts.py", "--repeats", "1", "--json", out, "--"],
        *["unicycle", "--grid", "--horizon", "0.02", "--samples", "4", "--seed", "0"],
        cwd=tmp_path,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    (tree,) = json.loads(out.read_text())["trees"].values()
    assert set(tree) == {"ikc", "nsa"}
    for row in tree.values():
        s = {k: v["median"] for k, v in row["seconds"].items()}
        assert set(s) == {"rollout", "physics", "law", "bookkeeping", "replay"}
        assert all(v > 0 for v in s.values()), s
        assert math.isclose(s["physics"] + s["law"] + s["bookkeeping"], s["rollout"])
    assert "bookkeeping" in proc.stdout


def test_the_planning_time_script_reports_each_planner_against_the_period(tmp_path):
    out = tmp_path / "plan.json"
    proc = run_python(
        ROOT / "speed" / "plan_time.py", "--systems", "unicycle,floating_arm",
        "--starts", "1", "--repeats", "1", "--json", out,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    systems = json.loads(out.read_text())["systems"]
    arm = systems["floating_arm"]  # it plans every 0.2 s (replan), commanding every 10 ms
    assert arm["benchmark"] == "mpc" and arm["ms_between_plans"]["nsa_mpc"] == 200.0
    result = systems["unicycle"]
    assert result["benchmark"] == "mpc" and result["ms_between_plans"]["nsa_mpc"] == 20.0
    assert set(result["ms_per_command"]) == {"nsa", "nsa_mpc", "mpc"}
    for spread in result["ms_per_command"].values():
        assert 0 < spread["min"] <= spread["median"] <= spread["max"]
    assert set(result["share_of_period"]) == set(result["ratio_to_nsa"]) == {"nsa_mpc", "mpc"}
