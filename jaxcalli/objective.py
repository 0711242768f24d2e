"""The minimum-jerk QP data as pure JAX functions of the waypoints and times (eq. 32-37, 44).

Per axis, with control points ``s`` (``m + 3`` of them), the objective is

    J(s) = w_g * integral_0^T S'''(t)^2 dt + sum_k w_k (S(t_k) - d_k)^2
         = s^T (w_g G + H^T W H) s - 2 (W d)^T H s + d^T W d,

with ``G`` the exact jerk Gram matrix, ``H`` the basis at the waypoint times and ``W = diag(w)``.
The three axes share ``G`` and ``H``, so they share one Hessian; only the linear term differs.
In the standard form used by every solver here,

    minimise  1/2 x^T P x + q^T x + c   subject to   A x = b,

with ``P = 2 (w_g G + H^T W H)`` ``(n, n)``, ``q = -2 H^T W d`` ``(n, 3)``, ``c = sum_k w_k |d_k|^2``,
and ``A x = b`` fixing the first three and last three control points to the first and last
waypoint: the vehicle is at rest (zero velocity and acceleration) at both ends.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from ._checks import check_problem
from .spline import DEGREE, Spline, basis_matrix, evaluate, jerk_gram, span_coefficients

__all__ = [
    "EliminatedQP",
    "MinJerkProblem",
    "QPData",
    "boundary_indices",
    "boundary_values",
    "eliminate",
    "jerk_cost",
    "jerk_integral",
    "fit_cost",
    "min_jerk_objective",
    "qp_data",
]


class MinJerkProblem(NamedTuple):
    """The data of one minimum-jerk problem (a pytree; every field may carry a batch axis).

    Attributes:
        waypoints: ``(N, 3)`` points ``d_k`` in metres.
        times: ``(N,)`` times ``t_k`` in seconds; ``times[0] == 0`` and ``times[-1] == T``.
        weights: ``(N,)`` fit weights ``w_k >= 0`` (dimensionless; 1 by default).
        w_g: ``()`` jerk weight in s^5, so that ``w_g * integral |S'''(t)|^2 dt`` is in m^2 like
            the fit term.
    """

    waypoints: Array
    times: Array
    weights: Array
    w_g: Array

    @property
    def duration(self) -> Array:
        """``()`` total time ``T = times[-1]`` in seconds."""
        return self.times[-1]


class QPData(NamedTuple):
    """A QP in standard form with one Hessian shared by ``d`` right-hand sides (the axes).

    Attributes:
        P: ``(n, n)`` symmetric positive semi-definite Hessian.
        q: ``(n, d)`` linear terms, one column per axis.
        c: ``()`` constant so that the objective value is the true ``J`` (>= 0).
        A: ``(r, n)`` equality-constraint matrix (shared by the axes).
        b: ``(r, d)`` equality right-hand sides.
    """

    P: Array
    q: Array
    c: Array
    A: Array
    b: Array


def boundary_indices(spans: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Indices of the fixed control points (first three, last three) and the free ones.

    Returns:
        ``(fixed, free)``: ``fixed`` has 6 entries, ``free`` has ``m - 3``.
    """
    n = spans + DEGREE
    fixed = (0, 1, 2, n - 3, n - 2, n - 1)
    free = tuple(range(3, n - 3))
    return fixed, free


def qp_data(problem: MinJerkProblem, spans: int) -> QPData:
    """Build the standard-form QP of :mod:`jaxcalli.objective` for ``spans`` spans.

    Args:
        problem: waypoints ``(N, 3)``, times ``(N,)``, weights ``(N,)``, ``w_g``.
        spans: number of spans ``m >= 4`` (static; ``m + 3`` control points per axis).

    Returns:
        :class:`QPData` with ``n = m + 3``, ``r = 6`` equality rows and ``d = 3`` axes.
    """
    problem = check_problem(problem, spans if isinstance(spans, int) and spans >= 4 else None)
    d, t, w = problem.waypoints, problem.times, problem.weights
    duration = problem.duration
    H = basis_matrix(t, spans, duration)  # (N, n)
    WH = w[:, None] * H
    P = 2.0 * (problem.w_g * jerk_gram(spans, duration) + H.T @ WH)
    P = 0.5 * (P + P.T)
    q = -2.0 * WH.T @ d
    c = jnp.sum(w[:, None] * d * d)
    fixed, _ = boundary_indices(spans)
    n = spans + DEGREE
    A = jnp.zeros((len(fixed), n), d.dtype).at[jnp.arange(len(fixed)), jnp.asarray(fixed)].set(1.0)
    return QPData(P=P, q=q, c=c, A=A, b=boundary_values(d))


def boundary_values(waypoints: Array) -> Array:
    """``(6, d)`` values of the fixed control points: three at the first waypoint, three at the last."""
    d = waypoints
    return jnp.concatenate([jnp.broadcast_to(d[0], (3, d.shape[1])), jnp.broadcast_to(d[-1], (3, d.shape[1]))])


class EliminatedQP(NamedTuple):
    """The QP in the free control points after the fixed ones are substituted (eq. 38-43).

    ``J(x) = 1/2 x^T P x + g^T x + const`` for the free control points ``x`` ``(n - 6, d)``.

    Attributes:
        P: ``(n - 6, n - 6)`` symmetric positive definite block ``P_PP``.
        g: ``(n - 6, d)`` ``q_P + P_PF x_F``.
        const: ``()`` ``c + q_F . x_F + 1/2 x_F^T P_FF x_F`` (m^2).
        x_fixed: ``(6, d)`` the fixed control points ``x_F``.
    """

    P: Array
    g: Array
    const: Array
    x_fixed: Array


def eliminate(data: QPData, spans: int) -> EliminatedQP:
    """Substitute the fixed boundary control points of :func:`qp_data`'s QP (``A`` selects them)."""
    fixed, free = (jnp.asarray(i) for i in boundary_indices(spans))
    P = 0.5 * (data.P + data.P.T)
    xF = data.b
    P_pp = P[free][:, free]
    g = data.q[free] + P[free][:, fixed] @ xF
    const = data.c + jnp.sum(data.q[fixed] * xF) + 0.5 * jnp.sum(xF * (P[fixed][:, fixed] @ xF))
    return EliminatedQP(P=P_pp, g=g, const=const, x_fixed=xF)


def jerk_integral(coefficients: Array, x: Array, alpha: Array) -> Array:
    """``()`` ``sum_axes integral |S'''(t)|^2 dt`` (m^2/s^5) of control points ``x`` ``(n, d)``.

    ``coefficients`` ``(m, 4, 4)`` are the spline's :func:`~jaxcalli.spline.span_coefficients`
    (zero on padded spans), ``alpha = m / T``. The jerk is constant on each span, so the integral is
    ``alpha**5`` times the sum of squares of its span values in ``u``; unlike ``x^T G x``, whose
    terms cancel to ``1e-16 |x|^2 |G|`` (far more than the jerk itself near a smooth optimum), this
    is accurate to rounding relative to the result. The one copy of the jerk integral.
    """
    m = coefficients.shape[0]
    third = 6.0 * coefficients[:, :, 3]  # (m, 4)
    windows = x[jnp.arange(m)[:, None] + jnp.arange(DEGREE + 1)[None, :]]  # (m, 4, d)
    jerk_u = jnp.einsum("ja,jad->jd", third, windows)
    return alpha**5 * jnp.sum(jerk_u * jerk_u)


def jerk_cost(spline: Spline) -> Array:
    """``()`` jerk integral ``sum_axes integral_0^T |S'''(t)|^2 dt`` in m^2/s^5 (exact; :func:`jerk_integral`)."""
    m = spline.spans
    return jerk_integral(jnp.asarray(span_coefficients(m)), spline.control_points, m / spline.duration)


def fit_cost(spline: Spline, problem: MinJerkProblem) -> Array:
    """``()`` weighted fit ``sum_k w_k |S(t_k) - d_k|^2`` in m^2."""
    residual = evaluate(spline, problem.times) - problem.waypoints
    return jnp.sum(problem.weights[:, None] * residual * residual)


def min_jerk_objective(spline: Spline, problem: MinJerkProblem) -> Array:
    """``()`` the objective ``J = w_g * jerk_cost + fit_cost`` evaluated directly on a spline."""
    return problem.w_g * jerk_cost(spline) + fit_cost(spline, problem)
