"""Where a result comes from: the commit of the code that ran, '-dirty' where the package,
the models or the benchmark files differ from it."""

import shutil
import subprocess

import pytest

from nsa.core.provenance import commit_of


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


def test_a_sweep_records_the_commit_of_when_it_started(monkeypatch):
    """The commit is read as a sweep starts: code changed (or committed) while it runs does
    not relabel what ran. The checkout is played by commit_of, which says "before" until
    the first controller's block has run, and "after" from then on."""
    from nsa.benchmark import default_benchmark
    from nsa.core import provenance
    from nsa.run import sweep
    from nsa.systems import get_system

    state = {"commit": "before"}
    monkeypatch.setattr(provenance, "commit_of", lambda package: state["commit"])
    provenance.git_commit.cache_clear()
    run_controller = sweep.run_controller

    def block_then_commit(*args, **kwargs):
        out = run_controller(*args, **kwargs)
        state["commit"] = "after"
        return out

    monkeypatch.setattr(sweep, "run_controller", block_then_commit)
    cls = get_system("unicycle")
    bench = default_benchmark(cls).with_overrides(size=1, horizon=0.1)
    try:
        summary, _, _ = sweep.sweep(bench.make_system(cls), bench, progress=False)
    finally:
        provenance.git_commit.cache_clear()
    assert summary["provenance"]["git_commit"] == "before"


def test_this_checkout_gives_its_own_commit():
    """git_commit reads the repository the package sits in (nsa/ at its top, wherever the
    module itself lies in the package): here, this checkout's HEAD."""
    from pathlib import Path

    from nsa.core import provenance

    root = Path(__file__).resolve().parents[1]
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    head = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
    ).stdout.strip()
    provenance.git_commit.cache_clear()
    try:
        assert provenance.git_commit() in (head, f"{head}-dirty")
    finally:
        provenance.git_commit.cache_clear()
