"""The closed loops of one `python -m nsa.bench` job and their replay, timed on request.

    python speed/replay.py '["unicycle", "--grid", "--horizon", "2"]'

Started by speed/bench_job.py, one process per source tree (the tree's nsa on PYTHONPATH).
It reads the job's arguments (nsa.bench's, without --threads) as nsa.bench reads them, so
that the system, starts, horizon, target, sensing, controllers and model values are the
job's. It records each controller's commands once (untimed), then answers each line of
stdin, a thread count T, with one JSON line on stdout: the seconds of `rollout()` of every
controller as the job's one chunk runs it on T threads (lanes as the job picks them), and
of its replay:

  replay   the Batch the closed loop steps (the same model, model values, starts placed by
           system.set_state, T threads) stepping the closed loop's own recorded commands:
           per step `batch.ctrl[:] = recorded[k]`, then `batch.step(ids=..., stage=the
           system's observe stage)` on the simulations the closed loop stepped at that
           step, and the system's `before_step` (what changes the medium with the state:
           the underwater vehicles' hydrodynamic forces, in Python, are physics the job
           runs), nothing else in Python; the stepping alone is timed (Batch
           construction, reset and placing are not). Its physics floor.

An empty line or the end of stdin ends it.
"""

from __future__ import annotations

import inspect
import json
import os
import sys
import time
from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from nsa.bench import parser
from nsa.cli import configure
from nsa.run.rollout import rollout

try:
    from nsa.run.lanes import default_lanes
except ImportError:  # a source tree from before lanes had their module (--tree)
    from nsa.run.rollout import default_lanes


def lanes_of(system, x0: np.ndarray, threads: int) -> int:
    """The lanes a rollout of the starts x0 takes by default in this source tree: by their
    count, or, in a tree from before that rule (--tree), by a probe of the system too."""
    if len(inspect.signature(default_lanes).parameters) == 3:
        return default_lanes(system, x0, threads)
    return default_lanes(len(x0), threads)


@dataclass
class Tape:
    """What a closed loop did, step by step: the commands and the simulations stepped."""

    commands: np.ndarray  # (K, B, nu): ctrl at each step taken
    ids: list  # per step: the simulations stepped (None: all)
    qpos: np.ndarray  # (B, nq) at the end
    live: np.ndarray  # (B,) not diverged at the end


def job(argv: list[str]):
    """The system, the benchmark and the parsed arguments, as `python -m nsa.bench` makes
    them from `argv`; SystemExit where the job would not run its grid in one chunk."""
    args = parser().parse_args(argv)
    system, benchmark, _ = configure(args)
    n = len(benchmark.initial_states(system))
    if n > args.chunk_size or args.marginal or args.resume:
        raise SystemExit(f"{argv}: the job would not run its {n} starts in one Batch")
    return system, benchmark, args


def closed_loop(system, benchmark, args, label: str, nthread: int, observer=None):
    """One `rollout()` of controller `label`, as the job's one chunk runs it
    (nsa.run.sweep.run_controller); its seconds. The controller is built fresh, untimed."""
    x0 = benchmark.initial_states(system)
    controller = benchmark.build_controllers()[label]
    start = time.perf_counter()
    rollout(
        system,
        controller,
        x0,
        benchmark.target_state(system),
        benchmark.horizon,
        benchmark.tolerances(system),
        sensing=benchmark.sensing,
        limiting=benchmark.limiting(label),
        record_mb=args.record_mb,  # one chunk of all the starts: the sweep's own sampling
        nthread=nthread,
        progress=False,
        points=np.arange(len(x0)),
        model_values=benchmark.model_values(system),
        observer=observer,
    )
    return time.perf_counter() - start


def record(system, benchmark, args, label: str) -> Tape:
    """The commands and stepped simulations of one closed loop (one lane: an observer's).
    The observer sees the batch after every step k (k = 0 before the first), its ctrl the
    command of the step just taken. The closed loop steps the simulations neither diverged
    nor scored (rollout._closed_loop's alive_ids: None while that is all of them), and
    takes no step after its last observation."""
    steps = max(1, round(benchmark.horizon / system.dt))
    B = len(benchmark.initial_states(system))
    commands = np.zeros((steps, B, system.model.nu))
    ids, scored, end = [], np.zeros(B, dtype=bool), {}

    def observer(k, batch, diverged):
        if k:
            commands[k - 1] = batch.ctrl
        ends = system.scored(batch)
        if ends is not None:
            scored[:] |= ends & ~diverged
        alive = ~(diverged | scored)
        now = None if alive.all() else np.flatnonzero(alive)
        same = bool(ids) and (now is ids[-1] or np.array_equal(now, ids[-1]))
        ids.append(ids[-1] if same else now)
        end.update(qpos=batch.qpos.copy(), live=~diverged)

    closed_loop(system, benchmark, args, label, 1, observer)
    taken = len(ids) - 1
    return Tape(commands[:taken], ids[:taken], end["qpos"], end["live"])


def replay(system, benchmark, tape: Tape, nthread: int) -> tuple[float, float]:
    """The seconds of stepping the recorded commands (module docstring), and how far the
    end states of the live simulations lie from the closed loop's."""
    x0 = benchmark.initial_states(system)
    batch = mujoco.batch.Batch(system.model, len(x0), nthread=nthread)
    model_values = benchmark.model_values(system)
    if model_values is not None:  # before the reset, as the closed loop
        model_values.apply(batch)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    system.set_state(batch, x0)
    batch.forward()
    ctrl, stage = batch.ctrl, system.observe_stage
    start = time.perf_counter()
    for u, ids in zip(tape.commands, tape.ids):
        ctrl[:] = u
        system.before_step(batch)
        try:
            batch.step(ids=ids, stage=stage)
        except mujoco.batch.SimulationError:  # the closed loop's failures, again
            pass
    seconds = time.perf_counter() - start
    gap = np.abs(batch.qpos[tape.live] - tape.qpos[tape.live])
    return seconds, float(gap.max(initial=0.0))


def serve(system, benchmark, args, tapes: dict[str, Tape], out) -> None:
    """Answer each thread count on stdin with the seconds of every controller's rollout
    and replay on that many threads."""
    x0 = benchmark.initial_states(system)
    for line in sys.stdin:
        if not line.strip():
            return
        nthread = int(line)
        answer = {"rollout_s": {}, "replay_s": {}, "mismatch": 0.0}
        answer["lanes"] = lanes_of(system, x0, nthread or os.cpu_count() or 1)
        for label, tape in tapes.items():
            answer["rollout_s"][label] = closed_loop(system, benchmark, args, label, nthread)
            seconds, gap = replay(system, benchmark, tape, nthread)
            answer["replay_s"][label] = seconds
            answer["mismatch"] = max(answer["mismatch"], gap)
        print(json.dumps(answer), file=out, flush=True)


def main() -> None:
    out = os.fdopen(os.dup(1), "w")  # the answers; anything else printed goes to stderr
    os.dup2(2, 1)
    system, benchmark, args = job(json.loads(sys.argv[1]))
    tapes = {label: record(system, benchmark, args, label) for label in benchmark.controllers}
    setup = {
        "benchmark": benchmark.name,
        "controllers": list(tapes),
        "points": len(benchmark.initial_states(system)),
        "steps": max(1, round(benchmark.horizon / system.dt)),
        "replayed_steps": {label: len(t.ids) for label, t in tapes.items()},
    }
    print(json.dumps(setup), file=out, flush=True)
    serve(system, benchmark, args, tapes, out)


if __name__ == "__main__":
    main()
