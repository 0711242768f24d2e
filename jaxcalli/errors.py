"""The one error hierarchy of jaxcalli.

Every error the package raises on purpose is a :class:`JaxcalliError`. Errors about what a caller
passed in are :class:`InputError` (also a :class:`ValueError`, so generic code that catches
``ValueError`` keeps working); their message names the argument or file and says what to change.
The CLI turns any :class:`JaxcalliError` into a one-line message and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "JaxcalliError",
    "InputError",
    "TrajectoryFileError",
    "SourceError",
    "SolverError",
    "InfeasibleError",
    "PlanCheckError",
    "PrecisionError",
    "BoundsFitWarning",
    "ConditioningWarning",
]


class JaxcalliError(Exception):
    """Base class of every error that jaxcalli raises on purpose."""


class InputError(JaxcalliError, ValueError):
    """A value passed by the caller is invalid; the message names it and says what to fix."""


class TrajectoryFileError(InputError):
    """A trajectory file is missing, not JSON, or does not follow the ``jaxcalli.trajectory`` format."""


class SourceError(InputError):
    """A handwriting source (character, SVG, JSON, InkML, Make Me a Hanzi file) cannot be read."""


class SolverError(JaxcalliError):
    """A numerical solve failed (singular system, no convergence, non-finite result)."""


class InfeasibleError(JaxcalliError):
    """The constraints cannot be met; ``min_duration`` (s), when known, is the shortest feasible total time."""

    def __init__(self, message: str, min_duration: float | None = None):
        super().__init__(message)
        self.min_duration = min_duration


class PlanCheckError(JaxcalliError):
    """A planned trajectory fails its checks (contacts, ink tolerance, clearance) at every time scale tried."""


class PrecisionError(JaxcalliError):
    """JAX is not running in float64; the planner needs ``jax.config.update("jax_enable_x64", True)``."""


class BoundsFitWarning(UserWarning):
    """Bounds pull the pen-down path far from the strokes (:func:`jaxcalli.plan_waypoints`); the
    pipeline's check refuses such plans instead (:class:`PlanCheckError`)."""


class ConditioningWarning(UserWarning):
    """The problem is so stiff (``w_g`` large against the fit weights at this knot spacing) that the
    QP solvers agree only to about ``eps`` times its stiffness ratio (`jaxcalli._checks.stiffness`)."""


class Terminated(KeyboardInterrupt):
    """The process was asked to stop by SIGTERM (how service managers, ``timeout`` and schedulers stop
    a process): handled like Ctrl-C (a clean stop), and the command exits with 143 (128 + 15)."""
