"""What the tests share: this package's command-line tools run in a fresh process."""

import os
import subprocess
import sys


def run_python(*args, cwd=None, path=(), env=None, timeout=600) -> subprocess.CompletedProcess:
    """`python ARGS` with this interpreter in a fresh process, its output captured as text:
    the folders `path` first on its PYTHONPATH (plug-ins, a toy system), and the entries of
    `env` set over this process's environment (None: unset)."""
    environ = dict(os.environ)
    if path:
        folders = [str(p) for p in path] + [environ.get("PYTHONPATH", "")]
        environ["PYTHONPATH"] = os.pathsep.join(f for f in folders if f)
    for name, value in (env or {}).items():
        if value is None:
            environ.pop(name, None)
        else:
            environ[name] = value
    return subprocess.run(
        [sys.executable, *(str(a) for a in args)],
        cwd=cwd,
        env=environ,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def run_bench(*args, **kwargs) -> subprocess.CompletedProcess:
    """`python -m nsa.bench ARGS` (`run_python`'s keywords)."""
    return run_python("-m", "nsa.bench", *args, **kwargs)
