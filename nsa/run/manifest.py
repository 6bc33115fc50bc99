"""The manifest of a chunked sweep: OUT/manifest.json, the chunks and the state of each.

It records what the sweep is (the system, the benchmark as JSON, the model's hash, the
record bound: together its fingerprint) and the command that started it, so that
`--resume OUT` refuses a folder of another sweep. Per chunk: state (pending, done,
failed), attempts, the last error. Only the coordinating process writes it, atomically.
"""

from __future__ import annotations

import hashlib
import json
import shlex
from pathlib import Path

from nsa.core.errors import UsageError
from nsa.run.chunks import Chunk
from nsa.run.results import write_atomic

NAME = "manifest.json"
PENDING, DONE, FAILED = "pending", "done", "failed"


def fingerprint(identity: dict) -> str:
    """sha256 of what makes two sweeps the same sweep (canonical JSON)."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


class Manifest:
    def __init__(self, out: Path, identity: dict, command: str, chunks: list[Chunk]):
        self.path = Path(out) / NAME
        self.identity = identity
        self.fingerprint = fingerprint(identity)
        self.command = command
        self.chunks = chunks
        self.state = {c.id: {"state": PENDING, "attempts": 0, "error": None} for c in chunks}

    def to_json(self) -> dict:
        return {
            "fingerprint": self.fingerprint,
            "identity": self.identity,
            "command": self.command,
            "chunk_size": max((c.stop - c.start for c in self.chunks), default=0),
            "chunks": [{"id": c.id, **c.to_json(), **self.state[c.id]} for c in self.chunks],
        }

    def save(self) -> None:
        write_atomic(self.path, json.dumps(self.to_json(), indent=1) + "\n")

    def mark(self, chunk: Chunk, state: str, error: str | None = None, attempt=False) -> None:
        entry = self.state[chunk.id]
        entry["state"], entry["error"] = state, error
        entry["attempts"] += int(attempt)

    def counts(self) -> dict[str, int]:
        states = [e["state"] for e in self.state.values()]
        return {s: states.count(s) for s in (PENDING, DONE, FAILED)}

    @staticmethod
    def first_argv(out: Path) -> list[str]:
        """The arguments of the command that started the sweep in `out` (UsageError, one
        line, where there is none)."""
        path = Path(out) / NAME
        try:
            command = json.loads(path.read_text())["command"]
            words = shlex.split(command)
        except FileNotFoundError:
            raise UsageError(f"--resume {out}: no {NAME} there; nothing to resume") from None
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise UsageError(f"--resume {out}: unreadable {NAME}: {err}") from None
        if words[:3] != ["python", "-m", "nsa.bench"]:
            raise UsageError(f"--resume {out}: {NAME} records no nsa.bench command: {command!r}")
        return words[3:]

    @classmethod
    def load(cls, out: Path, identity: dict) -> Manifest:
        """The manifest in `out`, refused (UsageError, one line) if it is another sweep's."""
        path = Path(out) / NAME
        try:
            data = json.loads(path.read_text())
            chunks = [Chunk(c["label"], c["start"], c["stop"], c["seed"]) for c in data["chunks"]]
        except FileNotFoundError:
            raise UsageError(f"--resume {out}: no {NAME} there; nothing to resume") from None
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise UsageError(f"--resume {out}: unreadable {NAME}: {err}") from None
        if data.get("fingerprint") != fingerprint(identity):
            differs = sorted(k for k in identity if data.get("identity", {}).get(k) != identity[k])
            raise UsageError(
                f"--resume {out}: that folder holds a different sweep ({', '.join(differs)} "
                f"differ; it was made by: {data.get('command')})"
            )
        m = cls(out, identity, data.get("command"), chunks)
        for c in data["chunks"]:
            m.state[f"{c['label']}.{c['start']}-{c['stop']}"] = {
                "state": c["state"],
                "attempts": int(c["attempts"]),
                "error": c["error"],
            }
        return m
