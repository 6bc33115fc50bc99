"""Where a result comes from: the commit of the code that ran, '-dirty' where the package,
the models or the benchmark files differ from it."""

import shutil
import subprocess

import pytest

from nsa.provenance import commit_of


def test_a_changed_package_model_or_benchmark_file_is_dirty(tmp_path):
    if shutil.which("git") is None:
        pytest.skip("no git")

    def git(*args):
        return subprocess.run(
            ["git", "-C", str(tmp_path), *args], capture_output=True, text=True, check=True
        ).stdout.strip()

    for folder in ("nsa", "models", "benchmarks", "docs"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "a.txt").write_text("one\n")
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "first")
    head = git("rev-parse", "HEAD")
    assert commit_of(tmp_path / "nsa") == head
    (tmp_path / "docs" / "a.txt").write_text("two\n")  # not the code: still clean
    assert commit_of(tmp_path / "nsa") == head
    for folder in ("nsa", "models", "benchmarks"):
        (tmp_path / folder / "a.txt").write_text("two\n")
        assert commit_of(tmp_path / "nsa") == f"{head}-dirty", folder
        (tmp_path / folder / "a.txt").write_text("one\n")
