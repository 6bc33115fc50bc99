"""The code passes the linter and the formatter configured in pyproject.toml (ruff).

ruff runs through the interpreter running the tests (`python -m ruff`), not from PATH: a
venv's python run without activating the venv has its ruff, while PATH may have none or
another one."""

import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff(*args: str) -> subprocess.CompletedProcess:
    if find_spec("ruff") is None:
        pytest.fail(f"ruff is not installed for {sys.executable}: pip install -e '.[test]'")
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args, str(ROOT)], capture_output=True, text=True
    )


def test_ruff_finds_nothing():
    proc = _ruff("check")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_ruff_format_leaves_everything_as_it_is():
    proc = _ruff("format", "--check")
    assert proc.returncode == 0, proc.stdout + proc.stderr
