"""Batch runs on Dask (``pip install jaxcalli[dask]``): one Dask task per bucket batch.

The client (the ``jaxcalli batch`` process) submits :func:`~jaxcalli.batch.tasks.size_task`
and :func:`~jaxcalli.batch.tasks.plan_task` calls with ``client.submit`` and gathers the results
with ``distributed.as_completed``; it alone writes the files and the manifest. Dask does the
scheduling and the fault tolerance: a task on a worker that dies is run again on another
(``distributed.scheduler.allowed-failures`` times, then it fails with ``KilledWorker`` and its
characters are recorded as failed), so every character is gathered once.

Workers need only jaxcalli with this extra installed (``dask worker tcp://HOST:8786 --nthreads 1``);
each task enables float64 in its worker process itself. See ``docs/batch.md``.
"""

from __future__ import annotations

import contextlib
import logging
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..errors import InputError

__all__ = ["DaskExecutor", "connect", "local_cluster"]

_MISSING = "Dask is not installed: pip install 'jaxcalli[dask]' (on the client and on every worker)"


def _distributed():
    try:
        import distributed
    except ImportError:
        raise InputError(_MISSING) from None
    return distributed


class DaskExecutor:
    """Run the calls as Dask tasks on ``client`` (a ``distributed.Client``)."""

    def __init__(self, client: Any):
        self.client = client
        self._futures: list = []
        self.description = f"Dask at {client.scheduler.address} ({len(client.nthreads())} workers now)"

    def run(self, fn: Callable, calls: Sequence[tuple]) -> Iterator[tuple[int, Any, BaseException | None]]:
        distributed = _distributed()
        prefix = f"jaxcalli-{getattr(fn, '__name__', 'task')}-{uuid.uuid4().hex[:8]}"
        futures = [self.client.submit(fn, *args, pure=False, key=f"{prefix}-{i}") for i, args in enumerate(calls)]
        index = {f.key: i for i, f in enumerate(futures)}
        self._futures = futures
        done = distributed.as_completed(futures)
        for f in done:
            if f.status == "finished":
                yield index[f.key], f.result(), None
            elif f.status == "error":
                yield index[f.key], None, f.exception()
            elif f.status != "cancelled":  # "cancelled": only after close(cancel=True)
                # finished, then lost with its worker before we read it: Dask runs it again; wait for that
                done.add(f)
        self._futures = []

    def close(self, cancel: bool = False) -> None:
        if cancel and self._futures:
            self.client.cancel(self._futures, force=True)
        self._futures = []


@contextlib.contextmanager
def connect(scheduler: str) -> Iterator[Any]:
    """A ``distributed.Client`` of the scheduler at ``scheduler`` (``tcp://HOST:PORT``), closed on exit."""
    distributed = _distributed()
    try:
        client = distributed.Client(scheduler, timeout="30s")
    except (OSError, TimeoutError) as e:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({e}); start one with `dask scheduler`") from None
    try:
        yield client
    finally:
        client.close()


@contextlib.contextmanager
def local_cluster(workers: int = 2) -> Iterator[Any]:
    """A client of a Dask ``LocalCluster`` of ``workers`` processes (one thread each), closed on exit."""
    distributed = _distributed()
    cluster = distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
    )
    try:
        with distributed.Client(cluster) as client:
            yield client
    finally:
        cluster.close()
