"""Status codes of every iterative solve in jaxcalli: one enum, whose messages are what users see.

Solvers return their status as an int32 array (so it works under ``jit`` and ``vmap``); on the
host, ``Status(int(code))`` gives the member and ``.message`` the words. The re-segmentation
statuses keep the wording that trajectory files have always recorded in ``stats.resegment.status``.
"""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.IntEnum):
    """Outcome of a QP solve or a re-segmentation (``int`` codes; ``.message`` for people)."""

    message: str

    def __new__(cls, code: int, message: str):
        member = int.__new__(cls, code)
        member._value_ = code
        member.message = message
        return member

    RUNNING = 0, "running"
    STALLED = 1, "mean relative decrease below rtol"
    GRADIENT_SMALL = 2, "gradient below gtol"
    MAX_ITER = 3, "iteration cap"
    LINE_SEARCH_FAILED = 4, "line search failed"
    CONVERGED = 5, "KKT residual below tol"
    SOLVED = 10, "solved"
    SOLVER_MAX_ITER = 11, "the QP solver reached its iteration cap"
    INFEASIBLE = 12, "infeasible"
    SOLVER_FAILED = 13, "the QP solver failed"

    @property
    def converged(self) -> bool:
        """True for a stop by a convergence test (or a solved QP)."""
        return self in (Status.STALLED, Status.GRADIENT_SMALL, Status.CONVERGED, Status.SOLVED)

    @classmethod
    def describe(cls, code) -> str:
        """The message of ``code`` (an int or a 0-d array)."""
        return cls(int(code)).message  # type: ignore[call-arg]  # by value: mypy sees __new__'s two arguments
