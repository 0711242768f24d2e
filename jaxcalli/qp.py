"""Equality-constrained QP solves: the KKT system and the elimination closed form (eq. 38-43).

Both solve ``minimise 1/2 x^T P x + q^T x + c  s.t.  A x = b`` for a :class:`~jaxcalli.objective.QPData`
with one shared Hessian and ``d`` right-hand sides. They are plain JAX linear algebra, so
``jax.grad``, ``jacfwd`` and ``vmap`` work through them without a custom rule.

Optimality (the KKT conditions) is written once, in :func:`kkt_residual`, and used by the tests.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import jax.scipy.linalg as jsl
from jax import Array

from .objective import QPData

__all__ = ["EqualityQPSolution", "kkt_residual", "qp_value", "solve_elimination", "solve_kkt"]


class EqualityQPSolution(NamedTuple):
    """Solution of an equality-constrained QP.

    Attributes:
        x: ``(n, d)`` primal solution (control points, one column per axis).
        multipliers: ``(r, d)`` Lagrange multipliers ``y`` of ``A x = b``, sign convention
            ``P x + q + A^T y = 0``.
        value: ``()`` optimal objective ``sum_axes 1/2 x^T P x + q^T x`` plus ``c``.
    """

    x: Array
    multipliers: Array
    value: Array


def qp_value(data: QPData, x: Array) -> Array:
    """``()`` objective ``sum_axes (1/2 x^T P x + q^T x) + c`` at ``x`` ``(n, d)``."""
    return 0.5 * jnp.sum(x * (data.P @ x)) + jnp.sum(data.q * x) + data.c


def kkt_residual(data: QPData, x: Array, multipliers: Array) -> tuple[Array, Array]:
    """Stationarity ``P x + q + A^T y`` ``(n, d)`` and feasibility ``A x - b`` ``(r, d)``."""
    return data.P @ x + data.q + data.A.T @ multipliers, data.A @ x - data.b


def solve_kkt(data: QPData) -> EqualityQPSolution:
    """Solve the KKT system ``[[P, A^T], [A, 0]] [x; y] = [-q; b]`` by one LU factorisation."""
    n, r = data.P.shape[0], data.A.shape[0]
    kkt = jnp.block([[data.P, data.A.T], [data.A, jnp.zeros((r, r), data.P.dtype)]])
    rhs = jnp.concatenate([-data.q, data.b], axis=0)
    sol = jnp.linalg.solve(kkt, rhs)
    x, y = sol[:n], sol[n:]
    return EqualityQPSolution(x=x, multipliers=y, value=qp_value(data, x))


def solve_elimination(data: QPData, fixed: tuple[int, ...], free: tuple[int, ...]) -> EqualityQPSolution:
    """The paper's closed form: fix ``x_F = b``, solve ``P_PP x_P = -(q_P + P_PF x_F)`` by Cholesky.

    Valid when ``A`` selects the control points ``fixed`` (``A[i, fixed[i]] == 1``, as built by
    :func:`~jaxcalli.objective.qp_data`). ``P_PP`` is positive definite whenever ``w_g > 0``:
    a spline with zero jerk is a quadratic, and the six fixed points force it to zero.
    The multipliers follow from the fixed rows of stationarity: ``y = -(P_F. x + q_F)``.

    Args:
        data: the QP.
        fixed: static indices of the fixed control points, in the order of the rows of ``A``.
        free: static indices of the free control points.
    """
    fixed_idx, free_idx = jnp.asarray(fixed), jnp.asarray(free)
    x_fixed = data.b
    P_pp = data.P[free_idx][:, free_idx]
    P_pf = data.P[free_idx][:, fixed_idx]
    rhs = -(data.q[free_idx] + P_pf @ x_fixed)
    x_free = jsl.cho_solve(jsl.cho_factor(P_pp, lower=True), rhs)
    n = data.P.shape[0]
    x = jnp.zeros((n, data.q.shape[1]), data.P.dtype).at[free_idx].set(x_free).at[fixed_idx].set(x_fixed)
    y = -(data.P[fixed_idx] @ x + data.q[fixed_idx])
    return EqualityQPSolution(x=x, multipliers=y, value=qp_value(data, x))
