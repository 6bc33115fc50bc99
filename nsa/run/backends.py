"""Where chunks run: here (`local`, no workers), a local process pool (`local`, --workers N)
or a Dask cluster (`dask`: --scheduler ADDRESS, or a LocalCluster of --workers processes).

Each back end is a concurrent.futures.Executor, kept (warm) from one sweep to the next
until `close()`; `executor(fresh=True)` replaces a process pool whose worker died, as such
a pool is broken for good.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor

from nsa.core.errors import UsageError


def exit_with_parent(parent: int, poll: float = 0.5) -> None:
    """In a worker process: end it once its parent `parent` (pid) is gone, so that a killed
    sweep leaves no workers simulating on. A killed parent closes nothing a busy worker
    would notice before its chunk ends (minutes), so a daemon thread polls the parent's
    pid; it runs beside the physics, which releases the GIL."""

    def watch():
        while os.getppid() == parent:
            time.sleep(poll)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class InProcess(Executor):
    """Runs each chunk at once in this process, as a sweep always did."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as err:  # the chunk's failure, reported through its future
            future.set_exception(err)
        return future


CONNECT_TIMEOUT_S = 5  # a scheduler answers within milliseconds when it is there


def _connect(address: str):
    """A Dask client of the scheduler at `address`, or a one-line UsageError within
    CONNECT_TIMEOUT_S where none answers (Dask's own wait is 30 s, then a traceback)."""
    import logging

    from distributed import Client

    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.CRITICAL)  # its retries would print a page
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        why = " ".join(str(err).split())
        raise UsageError(
            f"--scheduler {address}: no Dask scheduler answers there ({why})"
        ) from None
    finally:
        log.setLevel(level)


class Backend:
    def __init__(self, kind: str, workers: int, scheduler: str | None = None):
        self.kind, self.workers, self.scheduler = kind, workers, scheduler
        self._cluster = self._client = self._executor = None
        if kind == "dask":
            try:
                import distributed  # noqa: F401  (lazily: an optional extra)
            except ImportError:
                raise UsageError(
                    "--backend dask needs Dask: pip install 'nsa[dask]' (dask[distributed])"
                ) from None
            if scheduler is not None:  # now, so that a wrong address fails before anything
                self._client = _connect(scheduler)

    @property
    def in_process(self) -> bool:
        return self.kind == "local" and self.workers == 0

    @property
    def slots(self) -> int:
        """How many chunks to keep in flight."""
        if self.in_process:
            return 1
        if self._client is not None:
            return max(1, sum(self._client.nthreads().values()))
        return self.workers

    def executor(self, fresh: bool = False) -> Executor:
        if fresh and self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None
        if self._executor is None:
            self._executor = self._make()
        return self._executor

    def _make(self) -> Executor:
        if self.in_process:
            return InProcess()
        if self.kind == "local":
            # spawn: a fresh interpreter per worker, no forked MuJoCo or thread state
            ctx = multiprocessing.get_context("spawn")
            return ProcessPoolExecutor(
                self.workers, mp_context=ctx, initializer=exit_with_parent, initargs=(os.getpid(),)
            )
        if self._client is None:
            from distributed import Client, LocalCluster

            if self.scheduler is None:
                self._cluster = LocalCluster(
                    n_workers=self.workers or 2,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                )
            self._client = Client(self.scheduler or self._cluster)
        return self._client.get_executor(pure=False)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
