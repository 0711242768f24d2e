"""For tests that stop a command with Ctrl-C: the child's SIGINT at its default.

A process started in the background by a non-interactive shell (``nohup ... &``, some CI runners)
ignores SIGINT, and its children inherit that: Python then installs no KeyboardInterrupt handler,
and a test's ``send_signal(SIGINT)`` is silently ignored. The tests check what a user at a
terminal gets, so the child is started while this process handles SIGINT (a handled signal is
reset to its default in a new program; an ignored one stays ignored). Not ``preexec_fn``: that
forks a process that runs JAX's threads.
"""

import contextlib
import signal


@contextlib.contextmanager
def sigint_default():
    """Start the child processes of this block with SIGINT at its default."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
