"""Chunks: the unit of work of a sweep that scales out, and its result file.

A chunk is one controller of a benchmark on a block [start, stop) of its initial states.
`run_chunk(task)` runs it batched in one process (sweep.run_block) and writes its records,
sample times and trajectories to CHUNKS/ID.npz, atomically (a temporary name in the same
folder, then os.replace): a crash leaves either no file, a stale temporary one, or the
whole file. `read_chunk` checks a file (its zip CRCs, its keys, the chunk it claims to be)
and answers None for anything half-written or foreign, so that the chunk is run again.

Fault injection, for the tests of resuming: NSA_FAULT="ID:KIND[,ID:KIND...]" makes chunk ID
fail once, on its first attempt, as KIND says: `exit` (the process dies, os._exit),
`raise` (the chunk raises) or `partial` (half a temporary result file is written, then the
process dies). "Once" is a marker file CHUNKS/.fault-ID-KIND made as the fault fires.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

FAULT_ENV = "NSA_FAULT"


@dataclass(frozen=True)
class Chunk:
    label: str  # the controller
    start: int  # the block of initial states [start, stop)
    stop: int
    seed: int  # the sensing seed: each point's noise is keyed by (seed, global index)

    @property
    def id(self) -> str:
        return f"{self.label}.{self.start}-{self.stop}"

    def to_json(self) -> dict:
        return asdict(self)


def plan(labels, n_points: int, chunk_size: int, seed: int) -> list[Chunk]:
    """Every controller's starts in blocks of `chunk_size` (the last one shorter)."""
    return [
        Chunk(label, a, min(a + chunk_size, n_points), seed)
        for label in labels
        for a in range(0, n_points, chunk_size)
    ]


def chunk_path(folder: Path, chunk: Chunk) -> Path:
    return Path(folder) / f"{chunk.id}.npz"


def _fault(folder: Path, chunk: Chunk, kind: str) -> bool:
    """Whether NSA_FAULT (module docstring) asks this chunk to fail as `kind` now; once."""
    for item in filter(None, os.environ.get(FAULT_ENV, "").split(",")):
        cid, _, want = item.rpartition(":")
        marker = Path(folder) / f".fault-{cid}-{want}"
        if cid == chunk.id and want == kind and not marker.exists():
            marker.write_text("")
            return True
    return False


def run_chunk(task: dict) -> str:
    """Run one chunk (task: chunk, system, benchmark JSON, model_file, threads, record_mb,
    total_points, folder, fingerprint, marginal) and write its result file; its id."""
    from nsa.run.sweep import run_block  # MuJoCo is loaded in the worker, when it works

    chunk = Chunk(**task["chunk"])
    folder = Path(task["folder"])
    if _fault(folder, chunk, "exit"):
        os._exit(70)  # as a killed worker would: no exception, no cleanup
    if _fault(folder, chunk, "raise"):
        raise RuntimeError(f"injected fault in chunk {chunk.id}")
    r = run_block(
        task["system"],
        task["benchmark"],
        chunk.label,
        chunk.start,
        chunk.stop,
        model_file=task["model_file"],
        threads=task["threads"],
        record_mb=task["record_mb"],
        progress=task.get("progress", False),
        total_points=task["total_points"],
        marginal=task["marginal"],
    )
    meta = {"chunk": chunk.to_json(), "fingerprint": task["fingerprint"], "error": r.error}
    arrays = {f"record.{k}": v for k, v in r.records.items()}
    buffer = io.BytesIO()
    np.savez(
        buffer, meta=np.array(json.dumps(meta)), times=r.times, trajectory=r.trajectory, **arrays
    )
    data = buffer.getvalue()
    path = chunk_path(folder, chunk)
    tmp = folder / f".{path.name}.{os.getpid()}.tmp"
    with open(tmp, "wb") as f:
        if _fault(folder, chunk, "partial"):  # a crash in the middle of the write
            f.write(data[: len(data) // 2])
            f.flush()
            os._exit(70)
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return chunk.id


def read_chunk(folder: Path, chunk: Chunk, fingerprint: str):
    """The chunk's Rollout from its file, or None if there is none, or it is truncated,
    corrupt, or from another chunk or sweep."""
    from nsa.run.rollout import Rollout

    path = chunk_path(folder, chunk)
    if not path.exists():
        return None
    try:
        with np.load(path) as f:
            data = {k: f[k] for k in f.files}  # reading each member checks its CRC
        meta = json.loads(str(data.pop("meta")))
        records = {k.removeprefix("record."): v for k, v in data.items() if "." in k}
        n = chunk.stop - chunk.start
        ok = (
            meta["chunk"] == chunk.to_json()
            and meta["fingerprint"] == fingerprint
            and data["trajectory"].shape[0] == n
            and all(len(v) == n for v in records.values())
            and "converged" in records
        )
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError):
        return None
    if not ok:
        return None
    return Rollout(records, data["times"], data["trajectory"], meta["error"])


def remove_stale(folder: Path) -> list[Path]:
    """Temporary files a crash left behind (never a finished result)."""
    stale = sorted(Path(folder).glob(".*.npz.*.tmp"))
    for p in stale:
        p.unlink()
    return stale
