"""Speed of the batched closed loop against bare stepping: warm, repeated and interleaved.

    python speed/bench_rollout.py [--system unicycle] [--horizon 2] [--repeats 5]
                                  [--points N] [--memory-points 10000 | --no-memory]

Every variant simulates the same starts (the benchmark's grid, or --points uniform random
starts in its box) for the same number of steps K = horizon / timestep:
  bare Batch     one mujoco.batch.Batch set up as nsa.run.rollout does it, the controls fixed
                 (the robot moves, so contacts do work), `batch.step(nstep=K)`: no Python
                 between steps; on 1 thread and on all threads
  Batch per step the same, with one `batch.step(stage=...)` call per step, each with the
                 system's observe stage after it: the closed loop's calls without its
                 Python work, its floor; on 1 thread and on all threads
  closed loop    `nsa.run.rollout.rollout` with --controller (NSA), the whole call, and with
                 --compare (e.g. nsa_qp) in the same rounds; on 1 thread and on all
                 (as nsa.run.lanes.default_lanes picks, and both ways: in one Batch with
                 lanes = 1, and in one lane per thread); and
                 on 1 thread in one Batch its time inside Batch.step alone (StepTimer):
                 its physics under its own commands, told from its Python
  bare mj_step   `mujoco.mj_step(m, d, nstep=K)`, one MjData per start, one thread: the
                 classic reference
  naive loop     one MjData per simulation, observe, command and step per simulation in
                 Python (16 starts, K / 4 steps): what batching replaces
Each variant runs once untimed (a warm-up: first-touch memory, caches, thread pools), then
--repeats times round-robin (A B C D A B C D ...), so that a busy spell of a shared CPU
falls on every variant alike. Prints the median and min-max of microseconds per simulated
step per start, the ratios at equal threads (each the median of its per-round ratios, so
pairs measured side by side are compared), a final JSON line with every number, and the
peak memory of a --memory-points sweep in a fresh process.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import mujoco.batch
import numpy as np
from timing import spread

from nsa.benchmark import benchmark_path, load_benchmark
from nsa.control.limits import limit_controls
from nsa.run import rollout as rollout_module
from nsa.run.lanes import default_lanes
from nsa.run.rollout import rollout
from nsa.suite import SingleSim
from nsa.systems import OneData, get_system

NAIVE_POINTS = 16  # the per-simulation Python loop is slow: a subset says enough


def moving_controls(model: mujoco.MjModel) -> np.ndarray:
    """Fixed controls (nu,) that keep the robot moving: half of the nonzero end of each
    limited actuator's ctrlrange, 1 for an unlimited one."""
    lo, hi = model.actuator_ctrlrange.T
    end = np.where(hi != 0, hi, lo)
    return 0.5 * np.where(model.actuator_ctrllimited.astype(bool), end, 2.0)


def bare_batch(system, x0, steps, nthread, per_step=False):
    """One run: reset and place the Batch as rollout does (untimed), then K steps in one
    call, or with `per_step` in K calls of one step each, as the closed loop makes them:
    each with the forward pass to the system's observe stage after it (a fresh J where J
    comes from position-stage fields), so that it is the closed loop without its Python."""
    batch = mujoco.batch.Batch(system.model, len(x0), nthread=nthread)
    u = moving_controls(system.model)

    def run() -> float:
        batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        system.set_state(batch, x0)
        batch.forward()
        batch.ctrl[:] = u
        start = time.perf_counter()
        if per_step:
            for _ in range(steps):
                batch.step(stage=system.observe_stage)
        else:
            batch.step(nstep=steps)
        return time.perf_counter() - start

    return run, lambda: batch.qpos.copy()


def bare_mj_step(system, x0, steps):
    """One run: place one MjData per start (untimed), then mj_step(nstep=K) on each in turn.
    Each start has its own copy of the model too, so that what set_state writes per
    simulation into a Batch's expanded model fields (the underwater vehicle's current,
    its slides' axes) it writes here into that start's model, and both simulate the same."""
    models = [copy.copy(system.model) for _ in x0]
    datas = [mujoco.MjData(m) for m in models]
    u = moving_controls(system.model)

    def run() -> float:
        for m, d, x in zip(models, datas, x0):
            mujoco.mj_resetData(m, d)
            system.set_state(SingleSim(m, d), x[None])
            mujoco.mj_forward(m, d)
            d.ctrl[:] = u
        start = time.perf_counter()
        for m, d in zip(models, datas):
            mujoco.mj_step(m, d, nstep=steps)
        return time.perf_counter() - start

    return run, lambda: np.stack([d.qpos.copy() for d in datas])


def closed_loop(system, benchmark, label, x0, horizon, nthread, lanes=None):
    """One run of controller `label`: the whole `rollout` call, Batch construction and
    records included, with the benchmark's sensing and limiting; `lanes` as rollout's
    (None: its default, one lane per thread on big batches)."""
    target, tolerance = benchmark.target_state(system), benchmark.tolerances(system)
    controller = benchmark.build_controllers()[label]

    def run() -> float:
        start = time.perf_counter()
        rollout(
            system,
            controller,
            x0,
            target,
            horizon,
            tolerance,
            sensing=benchmark.sensing,
            limiting=benchmark.limiting(label),
            nthread=nthread,
            lanes=lanes,
            progress=False,
        )
        return time.perf_counter() - start

    return run


class StepTimer:
    """A Batch whose step() calls are timed, so that the closed loop's physics can be told
    from its Python: everything else passes through to the Batch itself."""

    real = rollout_module.Batch  # the sweep's Batch (nsa.systems.base.Batch)
    seconds = 0.0  # in step(), since the last reset, over every instance

    def __init__(self, *args, **kwargs):
        object.__setattr__(self, "_batch", StepTimer.real(*args, **kwargs))

    def __getattr__(self, name):
        return getattr(self._batch, name)

    def __setattr__(self, name, value):
        setattr(self._batch, name, value)

    def step(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return self._batch.step(*args, **kwargs)
        finally:
            StepTimer.seconds += time.perf_counter() - start


def closed_loop_physics(system, benchmark, label, x0, horizon):
    """One run of the closed loop on 1 thread in one Batch, returning only the time spent
    inside Batch.step: its physics under its own commands (which may cost more or less
    than bare stepping's fixed controls: contacts, solver iterations)."""
    run = closed_loop(system, benchmark, label, x0, horizon, 1, lanes=1)

    def physics() -> float:
        StepTimer.seconds = 0.0
        rollout_module.Batch = StepTimer  # the closed loop builds its Batch by this name
        try:
            run()
        finally:
            rollout_module.Batch = StepTimer.real
        return StepTimer.seconds

    return physics


def naive_loop(system, benchmark, controller, x0, steps):
    """The loop batching replaces: per simulation, per step, observe, command, step."""
    m = system.model
    target = benchmark.target_state(system)
    ctrlrange = np.where(m.actuator_ctrllimited[:, None], m.actuator_ctrlrange, [-np.inf, np.inf])
    datas = [mujoco.MjData(m) for _ in x0]

    def run() -> float:
        for d, x in zip(datas, x0):
            mujoco.mj_resetData(m, d)
            system.set_state(OneData(d), x[None])
            mujoco.mj_forward(m, d)
        start = time.perf_counter()
        for d in datas:
            view = OneData(d)
            for _ in range(steps):
                obs = system.observe(view)
                u = controller.command(system.error(target, obs.x), obs.J, obs.f)
                d.ctrl[:] = limit_controls(system.actuator_controls(u, view), ctrlrange)[0][0]
                mujoco.mj_step(m, d)
        return time.perf_counter() - start

    return run


PEAK_MEMORY = """
import resource, sys
from nsa.benchmark import benchmark_path, load_benchmark
from nsa.run.sweep import sweep
from nsa.systems import get_system
name, bench_name, label = sys.argv[1], sys.argv[2], sys.argv[3]
points, horizon = int(sys.argv[4]), float(sys.argv[5])
cls = get_system(name)
benchmark = load_benchmark(benchmark_path(cls, bench_name)).with_overrides(
    samples=points, horizon=horizon, controllers=[label])
system = benchmark.make_system(cls)
summary, _, _ = sweep(system, benchmark, progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def positive(kind):
    def parse(text):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    return parse


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--system", default="unicycle")
    p.add_argument("--benchmark", help="which of its benchmarks (default: its default)")
    p.add_argument("--controller", default="nsa", help="the closed loop's controller label")
    p.add_argument(
        "--compare",
        metavar="LABEL",
        help="a second controller of the benchmark, timed in the same rounds "
        "(e.g. nsa_qp), with its ratios to the first",
    )
    p.add_argument(
        "--horizon", type=positive(float), default=2.0, help="simulated seconds per timed run"
    )
    p.add_argument(
        "--repeats",
        type=positive(int),
        default=5,
        help="timed runs of each variant, after one warm-up",
    )
    p.add_argument(
        "--points",
        type=positive(int),
        default=None,
        help="random starts in the grid's box (seed 0); default: the grid",
    )
    p.add_argument(
        "--memory-points",
        type=positive(int),
        default=10_000,
        help="starts of the peak-memory sweep",
    )
    p.add_argument("--no-memory", action="store_true", help="skip the peak-memory sweep")
    p.add_argument(
        "--json",
        metavar="PATH",
        type=Path,
        help="also write the final JSON line there (e.g. results/speed/rollout_SYSTEM.json, "
        "from which speed/table.py renders the table of docs/scaling.md)",
    )
    args = p.parse_args()

    cls = get_system(args.system)
    benchmark = load_benchmark(benchmark_path(cls, args.benchmark))
    labels = [args.controller] + ([args.compare] if args.compare else [])
    benchmark = benchmark.with_overrides(controllers=labels)
    if args.points is not None:
        benchmark = benchmark.with_overrides(samples=args.points, seed=0)
    system = benchmark.make_system(cls)
    controller = benchmark.build_controllers()[args.controller]
    x0 = benchmark.initial_states(system)
    n = len(x0)
    steps = max(1, round(args.horizon / system.dt))  # as rollout counts them
    naive_x0, naive_steps = x0[:NAIVE_POINTS], max(1, steps // 4)
    threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()

    bare_one, final_one = bare_batch(system, x0, steps, nthread=1)
    bare_all, final_all = bare_batch(system, x0, steps, nthread=0)
    calls_one, final_calls = bare_batch(system, x0, steps, nthread=1, per_step=True)
    calls_all, _ = bare_batch(system, x0, steps, nthread=0, per_step=True)
    mj_step, final_mj = bare_mj_step(system, x0, steps)
    variants = {  # name: (label, run, steps, starts)
        "bare_batch_1": ("bare Batch, 1 thread", bare_one, steps, n),
        "bare_batch_all": ("bare Batch, all threads", bare_all, steps, n),
        "batch_per_step_1": ("Batch, one step() call per step, 1 thread", calls_one, steps, n),
        "batch_per_step_all": ("Batch, one step() call per step, all threads", calls_all, steps, n),
        "closed_loop_1": (
            f"closed loop ({args.controller}), 1 thread",
            closed_loop(system, benchmark, args.controller, x0, args.horizon, 1),
            steps,
            n,
        ),
        "closed_loop_all": (
            f"closed loop ({args.controller}), all threads",
            closed_loop(system, benchmark, args.controller, x0, args.horizon, 0),
            steps,
            n,
        ),
        "closed_loop_all_one_batch": (
            f"closed loop ({args.controller}), all threads, one Batch (lanes = 1)",
            closed_loop(system, benchmark, args.controller, x0, args.horizon, 0, lanes=1),
            steps,
            n,
        ),
        "closed_loop_all_lanes": (
            f"closed loop ({args.controller}), all threads, in lanes (one per thread)",
            closed_loop(system, benchmark, args.controller, x0, args.horizon, 0, lanes=threads),
            steps,
            n,
        ),
        "closed_loop_physics_1": (
            f"closed loop ({args.controller}), 1 thread, one Batch: its time in Batch.step",
            closed_loop_physics(system, benchmark, args.controller, x0, args.horizon),
            steps,
            n,
        ),
        "mj_step_1": ("bare mj_step, 1 thread", mj_step, steps, n),
        "naive_1": (
            f"naive Python loop, 1 thread ({len(naive_x0)} starts, {naive_steps} steps)",
            naive_loop(system, benchmark, controller, naive_x0, naive_steps),
            naive_steps,
            len(naive_x0),
        ),
    }
    if args.compare:
        for t, nthread in (("1", 1), ("all", 0)):
            variants[f"compare_{t}"] = (
                f"closed loop ({args.compare}), {'1 thread' if nthread else 'all threads'}",
                closed_loop(system, benchmark, args.compare, x0, args.horizon, nthread),
                steps,
                n,
            )
    us = {name: [] for name in variants}
    for round_ in range(args.repeats + 1):  # round 0 is the untimed warm-up
        for name, (_, run, k, starts) in variants.items():
            seconds = run()
            if round_:
                us[name].append(seconds / (k * starts) * 1e6)

    # The bare variants must simulate the same thing, or their ratios mean nothing.
    mismatch = float(
        max(np.abs(final() - final_mj()).max() for final in (final_one, final_all, final_calls))
    )

    ratio_defs = {  # name: (label, numerator, denominator)
        "closed_loop_over_bare_batch_1": (
            "closed loop / bare Batch, 1 thread",
            "closed_loop_1",
            "bare_batch_1",
        ),
        "closed_loop_over_bare_batch_all": (
            "closed loop / bare Batch, all threads",
            "closed_loop_all",
            "bare_batch_all",
        ),
        "one_batch_over_bare_batch_all": (
            "closed loop, one Batch / bare Batch, all threads",
            "closed_loop_all_one_batch",
            "bare_batch_all",
        ),
        "lanes_over_bare_batch_all": (
            "closed loop, in lanes / bare Batch, all threads",
            "closed_loop_all_lanes",
            "bare_batch_all",
        ),
        "closed_loop_over_batch_per_step_1": (
            "closed loop / Batch per step, 1 thread",
            "closed_loop_1",
            "batch_per_step_1",
        ),
        "closed_loop_over_batch_per_step_all": (
            "closed loop / Batch per step, all threads",
            "closed_loop_all",
            "batch_per_step_all",
        ),
        "closed_loop_physics_over_batch_per_step_1": (
            "closed loop's time in Batch.step / Batch per step, 1 thread",
            "closed_loop_physics_1",
            "batch_per_step_1",
        ),
        "closed_loop_1_over_mj_step": (
            "closed loop, 1 thread / bare mj_step",
            "closed_loop_1",
            "mj_step_1",
        ),
        "bare_batch_1_over_mj_step": (
            "bare Batch, 1 thread / bare mj_step",
            "bare_batch_1",
            "mj_step_1",
        ),
        "threads_speedup_bare_batch": (
            "speed-up from threads, bare Batch (1 / all)",
            "bare_batch_1",
            "bare_batch_all",
        ),
        "threads_speedup_closed_loop": (
            "speed-up from threads, closed loop (1 / all)",
            "closed_loop_1",
            "closed_loop_all",
        ),
        "threads_speedup_one_batch": (
            "speed-up from threads, closed loop in one Batch (1 / all)",
            "closed_loop_1",
            "closed_loop_all_one_batch",
        ),
        "naive_over_closed_loop_1": (
            "naive loop / closed loop, 1 thread",
            "naive_1",
            "closed_loop_1",
        ),
    }
    if args.compare:
        for t, threads_label in (("1", "1 thread"), ("all", "all threads")):
            ratio_defs[f"compare_over_closed_loop_{t}"] = (
                f"{args.compare} / {args.controller}, {threads_label}",
                f"compare_{t}",
                f"closed_loop_{t}",
            )
            ratio_defs[f"compare_over_bare_batch_{t}"] = (
                f"{args.compare} / bare Batch, {threads_label}",
                f"compare_{t}",
                f"bare_batch_{t}",
            )
    ratios = {name: spread(np.divide(us[a], us[b])) for name, (_, a, b) in ratio_defs.items()}
    chosen = default_lanes(len(x0), threads)  # what closed_loop_all ran
    times = {name: spread(v) for name, v in us.items()}

    print(
        f"{args.system}/{benchmark.name}, {args.controller}, {n} starts, {steps} steps "
        f"({args.horizon:g} s) per run, {args.repeats} interleaved runs after a warm-up; "
        f"all threads = {threads}; the default on all threads: {chosen} lane(s)"
    )
    print(f"  {'us per simulated step per start':58s} median   [min - max]")
    for name, (label, *_) in variants.items():
        t = times[name]
        print(f"  {label:58s} {t['median']:7.2f}  [{t['min']:.2f} - {t['max']:.2f}]")
    print(f"  {'ratios, median of the per-round ratios':58s}")
    for name, (label, *_) in ratio_defs.items():
        r = ratios[name]
        print(f"  {label:58s} {r['median']:7.2f}  [{r['min']:.2f} - {r['max']:.2f}]")
    print(f"  bare Batch (both ways) and bare mj_step end states differ by at most {mismatch:.1e}")

    peak = None
    if not args.no_memory:
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                PEAK_MEMORY,
                args.system,
                benchmark.name,
                args.controller,
                str(args.memory_points),
                "1.0",
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        peak = float(out.stdout.strip().splitlines()[-1])
        print(f"  peak memory of a {args.memory_points}-start, 1 s sweep: {peak:.0f} MB")
    line = json.dumps(
        {
            "system": args.system,
            "benchmark": benchmark.name,
            "controller": args.controller,
            "points": n,
            "steps": steps,
            "horizon": args.horizon,
            "repeats": args.repeats,
            "threads": threads,
            "default_lanes": chosen,
            "naive_points": len(naive_x0),
            "naive_steps": naive_steps,
            "us_per_step": times,
            "ratios": ratios,
            "bare_mismatch": mismatch,
            "memory_points": None if args.no_memory else args.memory_points,
            "peak_mb": peak,
        }
    )
    print(line)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(line + "\n")


if __name__ == "__main__":
    main()
