"""Where a batch run's tasks run: in this process, or in N local processes.

Both executors, and the Dask one (:mod:`jaxcalli.batch.distributed`), have one method that
matters, :meth:`run`: call ``fn(*args)`` for each tuple of ``calls`` and yield
``(index, result, exception)`` as each call finishes, in any order. :meth:`close` stops what is
still running (``cancel=True`` after Ctrl-C).
"""

from __future__ import annotations

import os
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


_CACHE_SETTINGS = (
    "jax_compilation_cache_dir",
    "jax_persistent_cache_min_compile_time_secs",
    "jax_persistent_cache_min_entry_size_bytes",
)


def _start_worker(cpus: Any, cache: dict) -> None:
    """Worker start-up: Ctrl-C is the client's to handle (it stops the workers itself); the
    worker takes a CPU of its own from the queue ``cpus`` (None: it is not pinned) and the
    client's persistent compilation cache settings (``cache``, empty: none)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if cpus is not None:
        os.sched_setaffinity(0, {cpus.get()})
    if cache:
        import jax

        for name, value in cache.items():
            jax.config.update(name, value)


def _client_cache() -> dict:
    """This process's persistent compilation cache settings, if JAX has a cache folder set ({} if not)."""
    import jax

    if not getattr(jax.config, "jax_compilation_cache_dir", None):
        return {}
    return {name: getattr(jax.config, name) for name in _CACHE_SETTINGS}


class LocalProcesses:
    """Run the calls in ``workers`` local processes (``spawn``: JAX is not fork-safe).

    Each process compiles each bucket's program once and keeps it for the run; with the client's
    persistent compilation cache (the ``jaxcalli`` command's, :mod:`jaxcalli.compile_cache`) the
    workers share it, so a program compiled by one is loaded by the others and by later runs.
    Where there are no more workers than CPUs this process may run on (and the platform can pin
    a process), each worker is pinned to a CPU of its own: XLA's CPU backend runs a thread per
    core in every process, and unpinned the workers' threads fight (``benchmarks/bench_workers.py``:
    on this project's 2-core machine, warm, two pinned workers plan 1.42x as fast as one process, two
    unpinned ones 0.71x). ``pin=False``
    leaves the workers to the operating system.
    """

    def __init__(self, workers: int, pin: bool = True):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        context = multiprocessing.get_context("spawn")
        available = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        cpus = None
        if pin and hasattr(os, "sched_setaffinity") and 1 < workers <= len(available):
            cpus = context.Queue()
            for cpu in available[:workers]:
                cpus.put(cpu)
        self.workers = workers
        self.pinned = cpus is not None
        self.description = f"{workers} local worker processes" + (", one per CPU" if self.pinned else "")
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_start_worker, initargs=(cpus, _client_cache())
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
