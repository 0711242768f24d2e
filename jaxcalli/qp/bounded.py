"""The bounded minimum-jerk QP (eq. 44, 53-54): scaled, eliminated, solved, and its Lagrangian.

With per-axis box bounds the three axes decouple into three QPs that share one Hessian. After
eliminating the six fixed boundary control points (:func:`~jaxcalli.objective.eliminate`;
``x`` = the ``m - 3`` free ones), each is

    minimise 1/2 x^T P x + g^T x    subject to    lower <= C x <= upper,

with two-sided rows: the accelerations at the inner knots ``1 .. m - 1`` (the rows ``L s``; rows 0
and ``m`` are fixed at 0 by the rest boundary) and, optionally, the velocity control points
``2 .. m - 1`` (rows ``K s``).

**Scaling.** ``L = alpha**2 L_u`` and ``K = alpha K_u`` with ``alpha = m / T``, while the Hessian
holds ``w_g alpha**5 G_u``. For short spans these differ by orders of magnitude, so the QP is posed
in normalised units: rows ``C = L_u`` (resp. ``K_u``), entries ``O(1)`` and independent of the
times, bounds divided by ``alpha**2`` (resp. ``alpha``), and objective divided by
``sigma = mean(diag P)``. The solution ``x`` is unchanged; the multipliers become
``z_SI = sigma z / alpha**2`` (``/ alpha`` for velocity rows). ``benchmarks/bench_bounded_qp.py``
measures the condition numbers before and after.

**Envelope check** (:func:`envelope_grad`): the gradient of the Lagrangian
(:func:`jaxcalli.qp.bounded_band.lagrangian`, shared by every bounded solver) in the problem data
at the fixed optimum ``(x*, z*)``, an independent formula for the optimal value's gradient.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from .._checks import check_problem, check_type, float64
from ..bounds import Bounds
from ..objective import MinJerkProblem, boundary_indices, eliminate, qp_data
from ..spans import check_span_count
from ..spline import DEGREE
from .band_rows import band_rows, dense_rows, scaled_bounds
from .banded import spline_tables
from .bounded_band import lagrangian
from .box import BoxQP, fingerprint, solve_box_qp
from .proxsuite import BIG, ProxsuiteSolver
from .solution import QPSolution

__all__ = ["ScaledQP", "bound_rows", "bounded_qp_data", "envelope_grad", "solve_bounded"]


def bound_rows(spans: int, velocity: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit rows ``(r, n)`` of :func:`~jaxcalli.qp.band_rows.band_rows` as a dense matrix, their ``alpha``
    powers and kinds (0 acceleration, 1 velocity)."""
    rows = band_rows(spans, velocity, numpy=True)
    return dense_rows(rows, spans + DEGREE), np.asarray(rows.power), np.asarray(rows.kind)


class ScaledQP(NamedTuple):
    """The bounded problem in the solver's units, and how to map back.

    Attributes:
        qp: the scaled, eliminated :class:`~jaxcalli.qp.box.BoxQP` (``n = m - 3`` free control points, 3 axes).
        sigma: ``()`` objective scale (``mean(diag P_free)``).
        alpha: ``()`` ``m / T`` in 1/s.
        const: ``()`` objective constant after elimination (m^2).
        row_scale: ``(r,)`` ``alpha**2`` (acceleration rows) or ``alpha`` (velocity rows).
        x_fixed: ``(6, 3)`` fixed boundary control points.
    """

    qp: BoxQP
    sigma: Array
    alpha: Array
    const: Array
    row_scale: Array
    x_fixed: Array


def bounded_qp_data(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False) -> ScaledQP:
    """Eliminate the boundary control points and scale (see the module docstring). Pure JAX."""
    reduced = eliminate(qp_data(problem, spans), spans)
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    rows = band_rows(spans, velocity, numpy=True)
    dense = dense_rows(rows, spans + DEGREE)
    C = jnp.asarray(dense[:, free])
    offset = jnp.asarray(dense[:, fixed]) @ reduced.x_fixed  # (r, 3)
    lower, upper, row_scale = scaled_bounds(bounds, rows, jnp.asarray(spans, jnp.int32), problem.duration)
    lo = jnp.clip(lower, -BIG, BIG) - offset
    hi = jnp.clip(upper, -BIG, BIG) - offset
    alpha = spans / problem.duration
    sigma = jnp.mean(jnp.diagonal(reduced.P))
    qp = BoxQP(P=reduced.P / sigma, g=reduced.g / sigma, C=C, lower=lo, upper=hi)
    return ScaledQP(qp=qp, sigma=sigma, alpha=alpha, const=reduced.const, row_scale=row_scale, x_fixed=reduced.x_fixed)


def problem_key(problem: MinJerkProblem, bounds: Bounds) -> Array:
    """Warm-start key of a bounded problem: what stays fixed while the times move."""
    return fingerprint(problem.waypoints, problem.weights, problem.w_g, *bounds)


def _assemble(problem: MinJerkProblem, spans: int, velocity: bool, scaled: ScaledQP, sol: QPSolution) -> QPSolution:
    """The full QP's solution (all control points, SI multipliers) from the scaled one."""
    fixed, free = (np.asarray(i) for i in boundary_indices(spans))
    n = spans + DEGREE
    x = sol.x
    s = jnp.zeros((n, 3), x.dtype).at[free].set(x).at[fixed].set(scaled.x_fixed)
    value = scaled.sigma * sol.value + scaled.const
    z_si = scaled.sigma * sol.bound_multipliers / scaled.row_scale[:, None]
    R = jnp.asarray(bound_rows(spans, velocity)[0]) * scaled.row_scale[:, None]  # (r, n) rows in SI
    data = qp_data(problem, spans)
    P = 0.5 * (data.P + data.P.T)
    y = -(P[fixed] @ s + data.q[fixed] + R[:, fixed].T @ z_si)
    return QPSolution(s, value, y, z_si, sol.active, sol.iterations, sol.status)


def solve_bounded(
    problem: MinJerkProblem,
    bounds: Bounds,
    spans: int,
    velocity: bool = False,
    on_failure: str = "raise",
    solver: ProxsuiteSolver | None = None,
) -> QPSolution:
    """The bounded minimum-jerk QP by proxsuite: all ``m + 3`` control points, SI multipliers.

    Jittable (``spans``, ``velocity``, ``on_failure``, ``solver`` static), differentiable in
    ``problem`` and ``bounds``, vmappable. Warm starts are keyed by :func:`problem_key`.
    """
    scaled = bounded_qp_data(problem, bounds, spans, velocity)
    sol = solve_box_qp(scaled.qp, key=problem_key(problem, bounds), solver=solver, on_failure=on_failure)
    return _assemble(problem, spans, velocity, scaled, sol)


def envelope_grad(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool = False):
    """The optimal value's gradient by the envelope theorem: ``dL/d(problem, bounds)`` at the optimum
    (proxsuite's solution held fixed; :func:`~jaxcalli.qp.bounded_band.lagrangian`). ``bounds``: a
    :class:`~jaxcalli.bounds.Bounds` (``BoundSpec.bounds(...)``); ``spans`` an integer >= 4.

    Returns:
        ``(value, (d_problem, d_bounds))`` with the gradients as pytrees like the inputs.
    """
    spans = check_span_count(spans)
    bounds = Bounds(*(float64(v, f"bounds.{f}") for f, v in zip(Bounds._fields, check_type(bounds, Bounds, "bounds"))))
    return _envelope_grad(check_problem(problem, spans), bounds, spans, bool(velocity))


@functools.partial(jax.jit, static_argnames=("spans", "velocity"))
def _envelope_grad(problem: MinJerkProblem, bounds: Bounds, spans: int, velocity: bool):
    sol = jax.lax.stop_gradient(solve_bounded(problem, bounds, spans, velocity))
    tables, rows = spline_tables(spans), band_rows(spans, velocity)
    return jax.value_and_grad(lambda p, b: lagrangian(p, tables, b, rows, sol), argnums=(0, 1))(problem, bounds)
