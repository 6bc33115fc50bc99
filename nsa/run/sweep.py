"""A sweep: every controller of a benchmark over the benchmark's initial states.

`run_controller` runs one controller of a benchmark over a block of its starts, on the
system and benchmark objects. `run_block` is the same work across a process boundary,
picklable by design (a system name, the benchmark as JSON, a controller label and a block
of the starts), so that a back end can send it to a worker, which decodes it there.
`sweep` runs every controller over all the starts in this process, and `summarize_sweep`
turns the rollouts into the summary that summary.json holds.
"""

from __future__ import annotations

import hashlib
import os
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from nsa.benchmark import Benchmark, benchmark_from_dict
from nsa.benchmark import ceiling as ceilings
from nsa.core import provenance
from nsa.core.errors import ResourceError
from nsa.run.marginal import grid_scale, perturbed
from nsa.run.metrics import null_line_distance, summarize
from nsa.run.rollout import Episode, Rollout, run_episode
from nsa.systems import System, get_system, system_ref


def run_block(
    system_name: str,
    benchmark_json: dict,
    label: str,
    start: int = 0,
    stop: int | None = None,
    *,
    model_file: str | None = None,
    **options,
) -> Rollout:
    """`run_controller` of controller `label` of the benchmark `benchmark_json`
    (Benchmark.to_json) on starts [start, stop), decoded here: the system by its name, on
    its own model or on the MJCF `model_file`; `options` are run_controller's."""
    benchmark = benchmark_from_dict(benchmark_json, f"benchmark {benchmark_json.get('name')}")
    system = benchmark.make_system(get_system(system_name), model_file)
    return run_controller(system, benchmark, label, start, stop, **options)


def run_controller(
    system: System,
    benchmark: Benchmark,
    label: str,
    start: int = 0,
    stop: int | None = None,
    *,
    threads: int = 0,
    record_mb: float = 64.0,
    progress: bool = False,
    total_points: int | None = None,
    marginal: int = 0,
) -> Rollout:
    """Controller `label` of `benchmark` on `system` from starts [start, stop). With
    `total_points` (the sweep's size) the block records the samples the whole sweep in one
    batch would (its Episode's sampled steps are the sweep's), so that blocks merge into
    exactly that sweep's records. With `marginal` = k, each start also runs k times moved
    far below any sensor's resolution (nsa.run.marginal), and the records say which points'
    outcomes changed (`marginal`)."""
    x0 = benchmark.initial_states(system)[start:stop]
    model_values = benchmark.model_values(system)
    if model_values is not None:  # the block's own points' values, as its starts
        model_values = model_values.take(np.arange(len(model_values.values))[start:stop])
    points = start + np.arange(len(x0))  # global indices: they key the sensing noise
    if marginal:  # k copies, each start moved, beside the starts in the same batch
        scale = system.to_internal(grid_scale(benchmark.grid, system.initial_names))
        x0 = np.concatenate([x0, *(perturbed(x0, scale, points, k) for k in range(marginal))])
        points = np.tile(points, marginal + 1)  # a moved start senses its own start's noise
        if model_values is not None:
            model_values = model_values.take(
                np.tile(np.arange(len(model_values.values)), marginal + 1)
            )
    controller = benchmark.build_controllers()[label]
    if total_points is None:  # this batch's own samples, each copy adding its budget
        simulations, budget = len(x0), record_mb * (marginal + 1)
    else:  # the whole sweep's, whatever the block and its copies: the blocks merge into it
        simulations, budget = total_points, record_mb
    episode = Episode.from_benchmark(
        benchmark, system, label, simulations=simulations, record_mb=budget
    )
    r = run_episode(
        system,
        controller,
        episode,
        x0,
        nthread=threads,
        progress=progress,
        desc=f"{system.name}/{label} ({len(points)} points)",
        points=points,
        model_values=model_values,
    )
    if not marginal:
        return r
    n = len(x0) // (marginal + 1)
    outcomes = r.records["converged"].reshape(marginal + 1, n)
    out = r.take(slice(0, n))
    out.records["marginal"] = (outcomes[1:] != outcomes[0]).any(axis=0)
    return out


# What a sweep holds per point and controller (its records, merged, and points.json built
# from them) and what a process holds before it sweeps: upper bounds of the peak that
# docs/scaling.md measures ("Memory of a chunked sweep"). The chunks' batches are bounded
# by the chunk size, the trajectories by --record-mb.
POINT_BYTES = 4096
PROCESS_MB = 400.0


def available_mb() -> float:
    """The memory this machine can give a new run (Linux: MemAvailable), in MB."""
    try:
        with open("/proc/meminfo") as f:
            info = dict(line.split(":", 1) for line in f)
        return int(info["MemAvailable"].split()[0]) / 1024
    except (OSError, KeyError, ValueError):  # not Linux: the physical memory
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20


def check_memory(points: int, controllers: int, record_mb: float) -> None:
    """ResourceError, before anything is built, for a sweep this machine cannot hold."""
    need = PROCESS_MB + controllers * (points * POINT_BYTES / 2**20 + record_mb)
    have = available_mb()
    if need > have:
        raise ResourceError(
            f"{points:,} initial states x {controllers} controllers need about "
            f"{need / 1024:,.1f} GB; this machine has {have / 1024:,.1f} GB available: "
            "fewer points (--size, --samples, --axis) or controllers (--controllers)"
        )


def marginal_points(system: System, benchmark: Benchmark, records: dict) -> dict | None:
    """How many points' outcomes hinge on the last bits, and their initial states (file
    units); None where the sweep did not check (nsa.run.marginal)."""
    if "marginal" not in records:
        return None
    where = np.flatnonzero(records["marginal"])
    initial = system.to_display(benchmark.initial_states(system)[where])
    return {
        "n": int(where.size),
        "components": list(system.initial_names),
        "points": initial.tolist(),
    }


def summarize_sweep(
    system: System, benchmark: Benchmark, rollouts: dict[str, Rollout], benchmark_file: Path | None
) -> dict:
    target = benchmark.target_state(system)
    measures = [m.name for m in system.measures]
    controllers = benchmark.build_controllers()
    summaries = {}
    ceiling, reached = ceilings.of_sweep(
        system,
        benchmark,
        benchmark_file,
        {label: r.records["converged"] for label, r in rollouts.items()},
    )
    for label, r in rollouts.items():
        s = summarize(r.records, measures)
        s["type"] = controllers[label].name
        s["gains"] = controllers[label].params()
        swept = benchmark.controllers[label].swept
        if swept is not None:  # a setting a gain sweep expanded
            s["sweep"] = swept
        s["null_line_distance"] = null_line_distance(system, target, r.records["final_state"])
        s["marginal"] = marginal_points(system, benchmark, r.records)
        if reached is not None:
            s["share_of_ceiling"] = ceilings.share(r.records["converged"], reached)
        if r.error is not None:  # only where it failed: earlier summaries stay as they were
            s["controller_error"] = r.error
        summaries[label] = s
    return {
        "system": system.name,
        "system_ref": system_ref(system),
        "grid": benchmark.grid.to_json(),
        "benchmark": benchmark.to_json(),
        "units": {m.name: m.unit for m in system.measures},
        "controllers": summaries,
        **({} if ceiling is None else {"ceiling": ceiling}),
        "versions": provenance.versions(),
        "machine": provenance.machine(),
        "provenance": {
            "date": datetime.now(UTC).isoformat(timespec="seconds"),
            "git_commit": provenance.git_commit(),
            "model_file": None if system.source is None else str(system.source.name),
            "model_sha256": None
            if system.source is None
            else provenance.model_sha256(system.source),
            "benchmark_file": None if benchmark_file is None else Path(benchmark_file).name,
            "benchmark_sha256": None
            if benchmark_file is None
            else hashlib.sha256(Path(benchmark_file).read_bytes()).hexdigest(),
        },
    }


def sweep(
    system: System,
    benchmark: Benchmark,
    *,
    benchmark_file: Path | None = None,
    threads: int = 0,
    record_mb: float = 64.0,
    progress: bool = True,
    marginal: int = 0,
) -> tuple[dict, np.ndarray, dict[str, Rollout]]:
    """Run every controller of `benchmark` over its grid on `system` (as `benchmark.make_system`
    makes it: its model with the benchmark's parameters and limits): the summary, the
    initial states (file units) and the rollouts by controller label; `marginal` as in
    run_controller."""
    provenance.git_commit()  # the commit of the code that runs: read before it runs
    rollouts = {
        label: run_controller(
            system,
            benchmark,
            label,
            threads=threads,
            record_mb=record_mb,
            progress=progress,
            marginal=marginal,
        )
        for label in benchmark.controllers
    }
    return (
        summarize_sweep(system, benchmark, rollouts, benchmark_file),
        system.to_display(benchmark.initial_states(system)),
        rollouts,
    )
