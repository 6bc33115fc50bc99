"""Where a result comes from: package versions, the machine, the code's git commit."""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = (
    "nsa",
    "mujoco",
    "numpy",
    "numba",
    "qpsolvers",
    "clarabel",
    "matplotlib",
    "mediapy",
    "imageio-ffmpeg",
    "pillow",
    "tqdm",
)


def versions() -> dict[str, str]:
    """The versions of Python and of the packages a result depends on."""
    return dict(_versions())


# Cached: the installed packages do not change under a running process, and reading their
# metadata cost every sweep's merge 20 ms (a serial part of a chunked sweep).
@functools.cache
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux), else what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpus": os.cpu_count(),
    }


@functools.cache  # asked once, when a sweep starts (sweep, scale.run): the code that runs
def git_commit() -> str | None:
    """The commit of the code that ran, with '-dirty' for uncommitted changes to the
    package, the models or the benchmark files; None when the package is not in a git
    checkout (an installed wheel)."""
    return commit_of(Path(__file__).resolve().parents[1])  # the package: nsa/, above core/


def commit_of(package: Path) -> str | None:
    """git_commit for the package folder `package` of a checkout."""
    try:

        def git(*args):
            return subprocess.run(
                ["git", "-C", str(package), *args],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            ).stdout.strip()

        top = Path(git("rev-parse", "--show-toplevel"))
        if package.parent != top:  # some other repository around an installed package
            return None
        # pathspecs from the top: relative ones would be read inside the package folder
        dirty = git(
            "status",
            "--porcelain",
            "--untracked-files=no",
            "--",
            *(f":/{d}" for d in (package.name, "models", "benchmarks")),
        )
        return git("rev-parse", "HEAD") + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def model_sha256(path: Path) -> str:
    """sha256 of an MJCF file and, in order, of every file it includes."""
    digest = hashlib.sha256()
    pending = [Path(path)]
    while pending:
        p = pending.pop(0)
        text = p.read_bytes()
        digest.update(text)
        pending += [
            p.parent / f
            for f in re.findall(rb'<include\s+file="([^"]+)"', text)
            for f in [f.decode()]
        ]
    return digest.hexdigest()
