"""The default span count of a plan, ``max(4, 2 (N - 1), ceil(T / 0.5 s))`` (no JAX work)."""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .options import DEFAULT_KNOT_INTERVAL

__all__ = ["default_spans", "spans_for"]


def default_spans(n_waypoints: int, duration: float) -> int:
    """Default span count ``max(4, 2 (N - 1), ceil(T / 0.5 s))``.

    Two spans per waypoint segment on average, and knots at most
    :data:`~jaxcalli.options.DEFAULT_KNOT_INTERVAL` apart, so long pen-down segments stay straight.
    """
    by_time = int(np.ceil(float(duration) / DEFAULT_KNOT_INTERVAL - 1e-9))
    return max(4, 2 * (int(n_waypoints) - 1), by_time)


def spans_for(problem, spans: int | None) -> int:
    """``spans``, or the default span count of ``problem``'s own plan (needs concrete times)."""
    if spans is not None:
        return int(spans)
    import jax

    try:
        duration = float(problem.times[-1])
    except (jax.errors.ConcretizationTypeError, TypeError):
        raise InputError(
            "spans is needed when problem.times is traced (under jit or vmap): pass spans= "
            "(e.g. the plan's spans, jaxcalli.default_spans(N, T) by default)"
        ) from None
    return default_spans(problem.times.shape[0], duration)
