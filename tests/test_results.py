"""The committed results stay lean: what git carries of results/ (tracked, or new and not
ignored) is under 15 MB, so that regenerating them does not bloat every clone."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIMIT_MB = 15.0


def test_what_git_carries_of_results_is_under_15_mb():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z", "results"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    ).stdout.split("\0")
    files = [ROOT / p for p in listed if p and (ROOT / p).is_file()]
    assert files, "git lists nothing under results/"
    size = sum(f.stat().st_size for f in files) / 2**20
    biggest = sorted(files, key=lambda f: f.stat().st_size)[-3:]
    assert size < LIMIT_MB, f"results/ carries {size:.1f} MB; the biggest: {biggest}"
