"""The bounded minimum-jerk QP on the band form: bounds in the rows' units, the interior-point
solve (:mod:`jaxcalli.qp.interior`), the full solution in SI units, and the Lagrangian in ``T``.

The rows are the unit rows of :func:`jaxcalli.qp.bounded.bound_rows` (acceleration control points
``1 .. m - 1``, then velocity ones ``2 .. m - 1``), so the bounds are the physical ones divided by
``alpha**2`` (``alpha`` for velocity) with ``alpha = m / T``: the only place the total time enters
the constraints. Where the unbounded optimum already meets every bound the interior-point method
stops at once with it (exact: no bound is active).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..bounds import Bounds
from ..objective import MinJerkProblem, boundary_indices
from . import banded
from .bounded import bound_rows
from .interior import InteriorSolution, band_rows, rows_matvec, rows_rmatvec, solve_interior
from .solution import QPSolution

__all__ = ["BandBoundedQP", "band_bounded_qp", "lagrangian_at", "solve_band_bounded"]


class BandBoundedQP(NamedTuple):
    """The band QP with its bound rows: ``lower <= C x <= upper`` in the unit rows' units.

    Attributes:
        data: :class:`~jaxcalli.qp.banded.BandedQP`.
        lower, upper: ``(r, 3)`` bounds on the unit rows (``±inf`` for none).
        row_scale: ``(r,)`` ``alpha**2`` (acceleration rows) or ``alpha`` (velocity rows).
    """

    data: banded.BandedQP
    lower: Array
    upper: Array
    row_scale: Array


def _scaled_bounds(bounds: Bounds, spans: int, velocity: bool, duration: Array) -> tuple[Array, Array, Array]:
    _, powers, kinds = bound_rows(spans, velocity)
    row_scale = (spans / duration) ** jnp.asarray(powers)
    kind = jnp.asarray(kinds)[:, None]

    def scaled(acc, vel):
        b = jnp.where(kind == 0, acc[None, :], vel[None, :])
        finite = jnp.isfinite(b)  # no bound: kept infinite, out of the derivative (inf * 0 would be NaN)
        return jnp.where(finite, jnp.where(finite, b, 0.0) / row_scale[:, None], b)

    return scaled(bounds.accel_lower, bounds.velocity_lower), scaled(bounds.accel_upper, bounds.velocity_upper), row_scale


def band_bounded_qp(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False) -> BandBoundedQP:
    """The QP of ``problem`` on ``spans`` spans with ``bounds`` (velocity rows if ``velocity``). Pure JAX."""
    data = banded.banded_qp(problem, banded.spline_tables(spans))
    lo, hi, row_scale = _scaled_bounds(bounds, spans, velocity, problem.duration)
    return BandBoundedQP(data, lo, hi, row_scale)


def _full_solution(qp: BandBoundedQP, sol: InteriorSolution, value: Array, spans: int, velocity: bool) -> QPSolution:
    rows = band_rows(spans, velocity)
    n = qp.data.band.shape[0]
    fixed, _ = boundary_indices(spans)
    residual = banded.band_matvec(qp.data.band, sol.x) + qp.data.q + rows_rmatvec(rows, sol.z, n)
    return QPSolution(
        x=sol.x,
        value=value,
        multipliers=-residual[np.asarray(fixed)],
        bound_multipliers=sol.z / qp.row_scale[:, None],
        active=sol.active,
        iterations=sol.iterations,
        status=sol.status,
    )


def solve_band_bounded(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False) -> QPSolution:
    """The bounded minimum-jerk QP by the banded interior-point method (jittable, vmappable, differentiable).

    Returns the full :class:`~jaxcalli.qp.solution.QPSolution`: ``x`` the ``(m + 3, 3)`` control
    points, the six boundary multipliers, the bound rows' multipliers in SI units (as
    :func:`jaxcalli.qp.bounded.solve_bounded`, whose answer it matches to the solvers' tolerances).
    """
    qp = band_bounded_qp(problem, bounds, spans, velocity)
    sol = solve_interior(qp.data, band_rows(spans, velocity), qp.lower, qp.upper)
    value = banded.objective_at(problem, banded.spline_tables(spans), sol.x)
    return _full_solution(qp, sol, value, spans, velocity)


def lagrangian_at(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool, x: Array, z: Array) -> Array:
    """``()`` the Lagrangian at fixed control points ``x`` ``(n, 3)`` and unit-row multipliers ``z`` ``(r, 3)``,
    as a function of the problem (its times): equal to the optimal value at the optimum, and its
    gradient there is the optimal value's (envelope theorem)."""
    lo, hi, _ = _scaled_bounds(bounds, spans, velocity, problem.duration)
    Cx = rows_matvec(band_rows(spans, velocity), x)
    bound = jnp.where(z > 0, hi, lo)
    on = (z != 0) & jnp.isfinite(bound)  # a multiplier is non-zero only on a finite bound
    terms = jnp.where(on, z * (Cx - jnp.where(on, bound, 0.0)), 0.0)
    return banded.objective_at(problem, banded.spline_tables(spans), x) + jnp.sum(terms)
