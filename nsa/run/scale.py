"""A sweep as chunks: plan them, run those not yet done on a back end, retry the failed ones
a bounded number of times, and merge the finished ones into the sweep's results.

The merged records are the concatenation of the chunks' in start order: every point's
outcome depends on that point alone (its noise is keyed by its global index, and a block
samples its trajectory as the whole sweep would), so the summary is the same whatever the
chunking or the back end. A chunk's file is found valid or it is run again: finished work
is never recomputed, nor counted twice.
"""

from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from nsa.benchmark import Benchmark
from nsa.core import provenance
from nsa.run import chunks as chunks_mod
from nsa.run.backends import Backend
from nsa.run.manifest import DONE, FAILED, PENDING, Manifest
from nsa.run.rollout import Rollout, concatenate
from nsa.run.sweep import summarize_sweep
from nsa.systems import System, system_ref

DEFAULT_CHUNK_SIZE = 4096  # points per chunk: a few MB of state and records per batch


@dataclass
class Outcome:
    summary: dict | None  # None when no controller finished
    initial: np.ndarray
    rollouts: dict[str, Rollout]  # the controllers whose every chunk finished
    failed: dict[str, str] = field(default_factory=dict)  # chunk id -> last error
    stats: dict[str, int] = field(default_factory=dict)


def identity(system: System, benchmark: Benchmark, record_mb: float, marginal: int = 0) -> dict:
    """What makes a sweep this sweep: its chunks' results depend on these and only these."""
    return {
        "system": system_ref(system),
        "benchmark": benchmark.to_json(),
        "model_sha256": None if system.source is None else provenance.model_sha256(system.source),
        "record_mb": record_mb,
        "marginal": marginal,
    }


def run(
    system: System,
    benchmark: Benchmark,
    out: Path,
    backend: Backend,
    *,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    retries: int = 2,
    resume: bool = False,
    threads: int | None = None,
    record_mb: float = 64.0,
    progress: bool = True,
    command: str = "",
    benchmark_file: Path | None = None,
    marginal: int = 0,
) -> Outcome:
    provenance.git_commit()  # the commit of the code that runs: read before it runs
    ident = identity(system, benchmark, record_mb, marginal)
    folder = Path(out) / "chunks"
    folder.mkdir(parents=True, exist_ok=True)
    initial = benchmark.initial_states(system)
    if resume:
        manifest = Manifest.load(out, ident)  # a UsageError if it is another sweep's
    else:
        for old in folder.glob("*.npz"):  # a fresh sweep reuses nothing of an earlier one
            old.unlink()
        plan = chunks_mod.plan(
            benchmark.controllers, len(initial), chunk_size, benchmark.sensing.seed
        )
        manifest = Manifest(out, ident, command, plan)
    stats = {"stale_removed": len(chunks_mod.remove_stale(folder))}

    # What is finished is what has a valid file, whatever the manifest last said.
    parts: dict[str, Rollout] = {}
    stats["corrupt"] = 0
    for c in manifest.chunks:
        r = chunks_mod.read_chunk(folder, c, manifest.fingerprint)
        if r is not None:
            parts[c.id] = r
            manifest.mark(c, DONE)
        elif manifest.state[c.id]["state"] == DONE or chunks_mod.chunk_path(folder, c).exists():
            stats["corrupt"] += 1  # truncated, corrupt or foreign: run it again
            manifest.mark(c, PENDING, "result file unreadable; recomputed")
    stats["reused"] = len(parts)
    manifest.save()

    model_file = None if system.source is None else str(system.source)
    todo = [c for c in manifest.chunks if c.id not in parts]
    task = {
        "system": system_ref(system),
        "benchmark": benchmark.to_json(),
        "model_file": model_file,
        "threads": (0 if backend.in_process else 1) if threads is None else threads,
        "record_mb": record_mb,
        "total_points": len(initial),
        "folder": str(folder),
        "fingerprint": manifest.fingerprint,
        "progress": progress and backend.in_process,
        "marginal": marginal,
    }
    stats.update(_execute(todo, task, backend, manifest, retries, parts, progress))
    failed = {c.id: manifest.state[c.id]["error"] for c in todo if c.id not in parts}

    rollouts = {}
    for label in benchmark.controllers:
        mine = [c for c in manifest.chunks if c.label == label]
        if all(c.id in parts for c in mine):
            rollouts[label] = concatenate(
                [parts[c.id] for c in sorted(mine, key=lambda c: c.start)]
            )
    summary = None
    if rollouts:
        summary = summarize_sweep(system, benchmark, rollouts, benchmark_file)
    stats.update(chunks=len(manifest.chunks), failed=len(failed))
    return Outcome(summary, system.to_display(initial), rollouts, failed, stats)


def _execute(todo, task, backend, manifest, retries, parts, progress) -> dict[str, int]:
    """Run the chunks `todo`, at most backend.slots in flight; a failure (the chunk raised,
    or its worker died) is retried up to `retries` times in this run, then left failed."""
    counts = {"ran": 0, "retried": 0}
    if not todo:
        return counts
    queue = list(todo)
    tries = dict.fromkeys((c.id for c in todo), 0)
    executor = backend.executor()
    running = {}
    bar = tqdm(
        total=len(todo), desc="chunks", disable=not progress or backend.in_process, unit="chunk"
    )
    try:
        while queue or running:
            while queue and len(running) < backend.slots:
                try:
                    future = executor.submit(
                        chunks_mod.run_chunk, {**task, "chunk": queue[0].to_json()}
                    )
                except BrokenProcessPool:
                    # A worker died since the last wait. The chunks in flight report it
                    # below and bring a fresh pool; with none in flight, get one here.
                    if running:
                        break
                    executor = backend.executor(fresh=True)
                    continue
                running[future] = queue.pop(0)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                c = running.pop(future)
                tries[c.id] += 1
                try:
                    future.result()
                    r = chunks_mod.read_chunk(Path(task["folder"]), c, task["fingerprint"])
                    if r is None:
                        raise RuntimeError("its result file is missing or unreadable")
                    parts[c.id] = r
                    manifest.mark(c, DONE, attempt=True)
                    counts["ran"] += 1
                    bar.update()
                except Exception as err:
                    if isinstance(err, BrokenProcessPool):
                        broken, err = True, "its worker process died"
                    else:
                        err = f"{type(err).__name__}: {' '.join(str(err).split())}"
                    again = tries[c.id] <= retries
                    manifest.mark(c, PENDING if again else FAILED, err, attempt=True)
                    if again:
                        counts["retried"] += 1
                        queue.append(c)
            manifest.save()
            if broken:  # a pool whose worker died takes no more work: a fresh one
                for c in running.values():  # their results were lost with it
                    queue.insert(0, c)
                running.clear()
                executor = backend.executor(fresh=True)
    finally:
        bar.close()
    return counts
