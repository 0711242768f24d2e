"""The equality-constrained QP as one KKT solve (dense LU) (its optimality residual: :func:`jaxcalli.qp.kkt_residual`).

``minimise 1/2 x^T P x + q^T x + c  s.t.  A x = b`` for a :class:`~jaxcalli.objective.QPData`
with one shared Hessian and ``d`` right-hand sides. Plain JAX linear algebra: ``jax.grad``,
``jacfwd`` and ``vmap`` work through it without a custom rule.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from ..objective import QPData
from .solution import QPSolution, quadratic_value, solved

__all__ = ["qp_value", "solve_kkt"]


def qp_value(data: QPData, x: Array) -> Array:
    """``()`` objective ``sum_axes (1/2 x^T P x + q^T x) + c`` at ``x`` ``(n, d)``."""
    return quadratic_value(data.P, data.q, data.c, x)


def solve_kkt(data: QPData) -> QPSolution:
    """Solve the KKT system ``[[P, A^T], [A, 0]] [x; y] = [-q; b]`` by one LU factorisation."""
    n, r = data.P.shape[0], data.A.shape[0]
    kkt = jnp.block([[data.P, data.A.T], [data.A, jnp.zeros((r, r), data.P.dtype)]])
    rhs = jnp.concatenate([-data.q, data.b], axis=0)
    sol = jnp.linalg.solve(kkt, rhs)
    x, y = sol[:n], sol[n:]
    return solved(x, qp_value(data, x), y)
