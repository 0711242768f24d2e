"""SIGTERM as a clean stop, shared by the long-running commands (``batch``, ``pad``): no JAX import."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from .errors import Terminated

__all__ = ["sigterm_as_interrupt"]


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within it, SIGTERM (service managers, ``timeout``, ``kill``) raises :class:`~jaxcalli.errors.Terminated`,
    a KeyboardInterrupt, so a command stops as cleanly as on Ctrl-C (summary, end record, lock
    released) and :func:`jaxcalli.cli.main` exits 143. Only in the main thread (where Python
    delivers signals); the previous handler is put back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise Terminated("terminated by SIGTERM")

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
