"""The paper's closed form (eq. 38-43): substitute the fixed control points, Cholesky of the rest."""

from __future__ import annotations

import jax.numpy as jnp
import jax.scipy.linalg as jsl

from ..objective import QPData, boundary_indices, eliminate
from .kkt import qp_value
from .solution import QPSolution, solved

__all__ = ["solve_elimination"]


def solve_elimination(data: QPData, spans: int) -> QPSolution:
    """Fix ``x_F = b``, solve ``P_PP x_P = -(q_P + P_PF x_F)`` by Cholesky (:func:`~jaxcalli.objective.eliminate`).

    Valid for the QP of :func:`~jaxcalli.objective.qp_data` (``A`` selects the six boundary
    control points). ``P_PP`` is positive definite whenever ``w_g > 0``: a spline with zero jerk
    is a quadratic, and the six fixed points force it to zero. The multipliers follow from the
    fixed rows of stationarity: ``y = -(P_F. x + q_F)``.
    """
    fixed, free = (jnp.asarray(i) for i in boundary_indices(spans))
    reduced = eliminate(data, spans)
    x_free = jsl.cho_solve(jsl.cho_factor(reduced.P, lower=True), -reduced.g)
    n = data.P.shape[0]
    x = jnp.zeros((n, data.q.shape[1]), data.P.dtype).at[free].set(x_free).at[fixed].set(reduced.x_fixed)
    y = -(data.P[fixed] @ x + data.q[fixed])
    return solved(x, qp_value(data, x), y)
