"""Where a batch run's tasks run: in this process, or in N local processes.

Both executors, and the Dask one (:mod:`jaxcalli.batch.distributed`), have one method that
matters, :meth:`run`: call ``fn(*args)`` for each tuple of ``calls`` and yield
``(index, result, exception)`` as each call finishes, in any order. :meth:`close` stops what is
still running (``cancel=True`` after Ctrl-C).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..errors import JaxcalliError

__all__ = ["InProcess", "LocalProcesses", "WorkerLost"]

Outcome = tuple[int, Any, BaseException | None]


class WorkerLost(JaxcalliError):
    """A local worker process died (killed, or out of memory); the run stops, and a rerun resumes."""


class InProcess:
    """Run every call here, one after the other (JAX still uses every local device)."""

    description = "this process"

    def run(self, fn: Callable, calls: Sequence[tuple]) -> Iterator[Outcome]:
        for i, args in enumerate(calls):
            try:
                result = fn(*args)
            except Exception as e:  # a task-level failure; the runner records it
                yield i, None, e
            else:
                yield i, result, None

    def close(self, cancel: bool = False) -> None:
        pass


def _ignore_sigint() -> None:
    """Worker start-up: Ctrl-C is the client's to handle (it stops the workers itself)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalProcesses:
    """Run the calls in ``workers`` local processes (``spawn``: JAX is not fork-safe).

    Each process compiles each bucket's program once and keeps it for the run.
    """

    def __init__(self, workers: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.workers = workers
        self.description = f"{workers} local worker processes"
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=_ignore_sigint
        )

    def run(self, fn: Callable, calls: Sequence[tuple]) -> Iterator[Outcome]:
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        futures = {self._pool.submit(fn, *args): i for i, args in enumerate(calls)}
        for f in as_completed(futures):
            e = f.exception()
            if isinstance(e, BrokenProcessPool):
                raise WorkerLost(
                    "a worker process died (killed, or out of memory); what it was planning is still to do: "
                    "rerun the same command to resume (with Dask, --dask local, lost work is rescheduled)"
                ) from None
            yield futures[f], None if e is not None else f.result(), e

    def close(self, cancel: bool = False) -> None:
        if not cancel:
            self._pool.shutdown(wait=True)
            return
        # Python < 3.14 has no public way to stop running workers (they hold no output, so
        # stopping them loses nothing); take them before shutdown() forgets them.
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        terminate = getattr(self._pool, "terminate_workers", None)
        if terminate is not None:
            terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            p.terminate()
        for p in processes:
            p.join(timeout=10)
