"""The default span count of a plan, ``max(4, 2 (N - 1), ceil(T / 0.5 s))`` (no JAX work)."""

from __future__ import annotations

import numpy as np

from ._numbers import check_count, check_positive
from .errors import InputError
from .limits import MAX_SPANS
from .options import DEFAULT_KNOT_INTERVAL

__all__ = ["check_span_count", "check_spans", "default_spans", "spans_for"]


def default_spans(n_waypoints: int, duration: float) -> int:
    """Default span count ``max(4, 2 (N - 1), ceil(T / 0.5 s))``.

    Two spans per waypoint segment on average, and knots at most
    :data:`~jaxcalli.options.DEFAULT_KNOT_INTERVAL` apart, so long pen-down segments stay straight.
    """
    n_waypoints = check_count(n_waypoints, "n_waypoints", 2)
    duration = check_positive(duration, "duration", "seconds")
    by_time = int(np.ceil(float(duration) / DEFAULT_KNOT_INTERVAL - 1e-9))
    spans = max(4, 2 * (int(n_waypoints) - 1), by_time)
    return check_spans(spans, f"{int(n_waypoints)} waypoints over {float(duration):.1f} s")


def check_spans(spans: int, detail: str = "") -> int:
    """``spans``, or an :class:`~jaxcalli.errors.InputError` when it exceeds :data:`~jaxcalli.limits.MAX_SPANS`
    (``detail`` says where the count came from)."""
    if spans > MAX_SPANS:
        raise InputError(
            f"the plan would need {spans} spline spans{f' ({detail})' if detail else ''}, "
            f"more than the limit of {MAX_SPANS}: raise the turning-point threshold (PathOptions.threshold: fewer "
            "turning points) or split the input into several characters"
        )
    return spans


def check_span_count(spans) -> int:
    """A span count asked for by a caller, as an ``int``: an integer >= 4 (the rest boundary fixes 6
    of the ``m + 3`` control points) and at most :data:`~jaxcalli.limits.MAX_SPANS`; else an
    :class:`~jaxcalli.errors.InputError` naming ``spans``."""
    if isinstance(spans, bool) or not isinstance(spans, (int, np.integer)) or spans < 4:
        raise InputError(
            f"spans must be an integer >= 4 (the number of spline spans; the rest boundary fixes 6 "
            f"of the m + 3 control points), got {spans!r} (options such as gradient= are keyword arguments)"
        )
    return check_spans(int(spans), "asked for")


def spans_for(problem, spans: int | None) -> int:
    """``spans`` (checked: an integer >= 4), or the default span count of ``problem``'s own plan
    (needs concrete times)."""
    if spans is not None:
        return check_span_count(spans)
    import jax

    try:
        times = np.asarray(problem.times)  # on the host: no eager JAX slice
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        raise InputError(
            "spans is needed when problem.times is traced (under jit or vmap): pass spans= "
            "(e.g. the plan's spans, jaxcalli.default_spans(N, T) by default)"
        ) from None
    return default_spans(times.shape[0], float(times[-1]))
