"""The bounded minimum-jerk QP on the band form: its data, the interior-point solve
(:mod:`jaxcalli.qp.interior`) as a full :class:`~jaxcalli.qp.solution.QPSolution` in SI units, and
the one Lagrangian of the bounded QP (every bounded solver's envelope gradient uses it).

The rows are :func:`jaxcalli.qp.band_rows.band_rows` (unit rows), so the bounds are the physical
ones divided by ``alpha**2`` (``alpha`` for velocity) with ``alpha = m / T``
(:func:`~jaxcalli.qp.band_rows.scaled_bounds`). Where the unbounded optimum already meets every
bound the interior-point method stops at once with it (exact: no bound is active). Padded spline
tables and rows (:mod:`jaxcalli.batched`) are allowed: padded control points are pinned to zero and
padded rows have infinite bounds. Every function takes the optional tracking term
(:class:`~jaxcalli.qp.tip.Tracking`: the QP of ``J + w P``, per-axis bands).
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from ..bounds import Bounds
from ..objective import MinJerkProblem
from . import banded
from .band_rows import BandRows, rows_matvec, rows_rmatvec, scaled_bounds
from .interior import solve_interior
from .solution import QPSolution
from .tip import Tracking

__all__ = ["BandBoundedQP", "KKTResidual", "band_bounded_qp", "kkt_residual", "lagrangian", "solve_band_bounded"]


class BandBoundedQP(NamedTuple):
    """The band QP with its bound rows: ``lower <= C x <= upper`` in the unit rows' units.

    Attributes:
        data: :class:`~jaxcalli.qp.banded.BandedQP`.
        lower, upper: ``(r, 3)`` bounds on the unit rows (``±inf`` for none).
        row_scale: ``(r,)`` ``alpha**2`` (acceleration rows), ``alpha`` (velocity rows), 1 (empty rows).
    """

    data: banded.BandedQP
    lower: Array
    upper: Array
    row_scale: Array


def band_bounded_qp(
    problem: MinJerkProblem, tables: banded.SplineTables, bounds: Bounds, rows: BandRows, tracking: Tracking | None = None
) -> BandBoundedQP:
    """The QP of ``problem`` on the (possibly padded) ``tables`` with ``bounds`` on ``rows``. Pure JAX."""
    data = banded.banded_qp(problem, tables, tracking)
    lo, hi, row_scale = scaled_bounds(bounds, rows, tables.spans, problem.duration)
    return BandBoundedQP(data, lo, hi, row_scale)


def solve_band_bounded(
    problem: MinJerkProblem, tables: banded.SplineTables, bounds: Bounds, rows: BandRows, tracking: Tracking | None = None
) -> QPSolution:
    """The bounded minimum-jerk QP by the banded interior-point method (jittable, vmappable, differentiable).

    Returns the full :class:`~jaxcalli.qp.solution.QPSolution`: ``x`` the ``(m_b + 3, 3)`` control
    points, the six boundary multipliers, the bound rows' multipliers in SI units, ``value`` the
    objective as a sum of squares (:func:`~jaxcalli.qp.banded.objective_at`, with ``w P`` when ``tracking``).
    """
    qp = band_bounded_qp(problem, tables, bounds, rows, tracking)
    sol = solve_interior(qp.data, rows, qp.lower, qp.upper)
    n = qp.data.q.shape[0]
    residual = banded.hessian_matvec(qp.data.band, sol.x) + qp.data.q + rows_rmatvec(rows, sol.z, n)
    return QPSolution(
        x=sol.x,
        value=banded.objective_at(problem, tables, sol.x, tracking),
        multipliers=-residual[banded.boundary_rows(tables)],
        bound_multipliers=sol.z / qp.row_scale[:, None],
        active=sol.active,
        iterations=sol.iterations,
        status=sol.status,
    )


def lagrangian(
    problem: MinJerkProblem,
    tables: banded.SplineTables,
    bounds: Bounds | None,
    rows: BandRows | None,
    solution: QPSolution,
    tracking: Tracking | None = None,
) -> Array:
    """``()`` the Lagrangian of the minimum-jerk QP at a fixed ``solution`` (its control points ``x``,
    boundary multipliers ``y`` and SI bound multipliers ``z``), as a function of the problem and the
    bounds:

        ``J(x) + y . (x_boundary - d_boundary) + sum_i z_i (alpha**p_i C_i x - b_i)``

    over the bound rows with a non-zero multiplier, ``b_i`` the bound on the side its sign names,
    ``d_boundary`` the first waypoint three times and the last three times. Equal to the optimal
    value at the optimum, and its gradient there is the optimal value's (envelope theorem), for
    every solver (:mod:`jaxcalli.qp.solvers`). Without bounds, the bound term is absent; with
    ``tracking``, ``J`` is ``J + w P`` (the QP's objective, so the envelope theorem holds for it too).
    """
    x = solution.x
    value = banded.objective_at(problem, tables, x, tracking)
    d = problem.waypoints
    pinned = jnp.concatenate([jnp.broadcast_to(d[0], (3, d.shape[1])), jnp.broadcast_to(d[-1], (3, d.shape[1]))])
    value = value + jnp.sum(solution.multipliers * (x[banded.boundary_rows(tables)] - pinned))
    if bounds is None or rows is None:
        return value
    z = solution.bound_multipliers
    lo, hi, row_scale = scaled_bounds(bounds, rows, tables.spans, problem.duration)
    bound = jnp.where(z > 0, hi, lo)
    on = (z != 0) & jnp.isfinite(bound)  # a multiplier is non-zero only on a finite bound
    z_unit = z * row_scale[:, None]
    terms = jnp.where(on, z_unit * (rows_matvec(rows, x) - jnp.where(on, bound, 0.0)), 0.0)
    return value + jnp.sum(terms)


class KKTResidual(NamedTuple):
    """The optimality residual of a :class:`~jaxcalli.qp.solution.QPSolution` in SI units, per axis ``(3,)``.

    Attributes:
        stationarity: ``max |P x + q + A^T y + R^T z|`` over the control points (m).
        feasibility: the largest violation of the equality rows (the pinned boundary control
            points, m) and of the bound rows (m/s^2 or m/s).
        complementarity: ``max |z_i| * distance of row i from the bound its sign names``.
    """

    stationarity: Array
    feasibility: Array
    complementarity: Array


def kkt_residual(
    problem: MinJerkProblem,
    tables: banded.SplineTables,
    bounds: Bounds | None,
    rows: BandRows | None,
    solution: QPSolution,
    tracking: Tracking | None = None,
) -> KKTResidual:
    """The optimality residual of ``solution`` for the minimum-jerk QP of ``problem`` (any solver; the
    one copy, for tests and diagnostics): zero, to rounding, exactly at the optimum."""
    data = banded.banded_qp(problem, tables, tracking)
    x, n = solution.x, solution.x.shape[0]
    fixed = banded.boundary_rows(tables)
    grad = banded.hessian_matvec(data.band, x) + data.q
    grad = grad.at[fixed].add(solution.multipliers)
    equality = jnp.max(jnp.abs(jnp.where(data.pinned[:, None], x - data.x_pinned, 0.0)), axis=0)
    if bounds is None or rows is None:
        return KKTResidual(jnp.max(jnp.abs(grad), axis=0), equality, jnp.zeros_like(equality))
    lo, hi, row_scale = scaled_bounds(bounds, rows, tables.spans, problem.duration)
    z_unit = solution.bound_multipliers * row_scale[:, None]
    grad = grad + rows_rmatvec(rows, z_unit, n)
    Cx = rows_matvec(rows, x)
    scale = row_scale[:, None]
    over = jnp.maximum(jnp.where(jnp.isfinite(hi), Cx - hi, 0.0), jnp.where(jnp.isfinite(lo), lo - Cx, 0.0))
    gap = jnp.where(
        solution.bound_multipliers > 0,
        jnp.where(jnp.isfinite(hi), hi - Cx, jnp.inf),
        jnp.where(solution.bound_multipliers < 0, jnp.where(jnp.isfinite(lo), Cx - lo, jnp.inf), 0.0),
    )
    return KKTResidual(
        stationarity=jnp.max(jnp.abs(grad), axis=0),
        feasibility=jnp.maximum(equality, jnp.max(jnp.maximum(over, 0.0) * scale, axis=0, initial=0.0)),
        complementarity=jnp.max(jnp.abs(solution.bound_multipliers * gap * scale), axis=0, initial=0.0),
    )
