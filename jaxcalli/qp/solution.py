"""The one solution type of every QP solve in jaxcalli, and the QP value written once."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array

from ..status import Status

__all__ = ["QPSolution", "nan_unless_solved", "quadratic_value", "solution_error", "solved"]


class QPSolution(NamedTuple):
    """Solution of a QP ``min 1/2 x^T P x + q^T x + c`` s.t. equality rows ``A x = b`` and bound
    rows ``lower <= R x <= upper``, one column per axis (a pytree; fields may carry batch axes).

    Sign convention of the multipliers: ``P x + q + A^T y + R^T z = 0``.

    Attributes:
        x: ``(n, d)`` primal solution (control points, m, for the planner's QPs).
        value: ``()`` optimal objective, summed over the axes, constant included (m^2).
        multipliers: ``(r_eq, d)`` multipliers ``y`` of the equality rows (for the planner: the
            six fixed boundary control points).
        bound_multipliers: ``(r, d)`` multipliers ``z`` of the bound rows (SI units for the
            planner's QPs), > 0 at an upper bound, < 0 at a lower one; ``(0, d)`` without bounds.
        active: ``(r, d)`` int8, +1 upper active, -1 lower active, 0 inactive.
        iterations: ``(d,)`` int32 iterations of an iterative solver (0 for a direct solve).
        status: ``(d,)`` int32 :class:`~jaxcalli.status.Status` codes per axis.
    """

    x: Array
    value: Array
    multipliers: Array
    bound_multipliers: Array
    active: Array
    iterations: Array
    status: Array


def quadratic_value(P: Array, q: Array, c: Array, x: Array) -> Array:
    """``()`` ``sum_axes (1/2 x^T P x + q^T x) + c`` for ``x`` ``(n, d)``."""
    return 0.5 * jnp.sum(x * (P @ x)) + jnp.sum(q * x) + c


def solved(x: Array, value: Array, multipliers: Array) -> QPSolution:
    """A :class:`QPSolution` of a direct equality solve (no bound rows, status solved)."""
    d = x.shape[-1]
    return QPSolution(
        x=x,
        value=value,
        multipliers=multipliers,
        bound_multipliers=jnp.zeros((0, d), x.dtype),
        active=jnp.zeros((0, d), jnp.int8),
        iterations=jnp.zeros((d,), jnp.int32),
        status=jnp.full((d,), int(Status.SOLVED), jnp.int32),
    )


def nan_unless_solved(sol: QPSolution) -> QPSolution:
    """``sol`` with the control points and multipliers of every axis not solved NaN, and its value NaN
    unless every axis is solved (traced code): a failed or infeasible solve then has no finite
    value and no finite derivative, and its ``status`` says why."""
    axis = jnp.where(sol.status == int(Status.SOLVED), 1.0, jnp.nan)  # (d,); a product: NaN tangents too
    nan = lambda a: a * axis[None, :]
    return sol._replace(
        x=nan(sol.x),
        value=sol.value * jnp.prod(axis),
        multipliers=nan(sol.multipliers),
        bound_multipliers=nan(sol.bound_multipliers),
    )


def solution_error(sol: QPSolution):
    """``None``, or the error that says why a (host) solution is not usable: an axis not solved
    (:class:`~jaxcalli.errors.InfeasibleError` where its status says infeasible, else
    :class:`~jaxcalli.errors.SolverError`), or non-finite control points. The caller raises it, or
    keeps it as a value (:attr:`jaxcalli.batched.BatchPlan.error`)."""
    import numpy as np

    from ..errors import InfeasibleError, SolverError

    status = np.asarray(sol.status)
    if np.any(status != int(Status.SOLVED)):
        axis = int(np.flatnonzero(status != int(Status.SOLVED))[0])
        code = Status(int(status[axis]))  # type: ignore[call-arg]  # the member of a code
        if code == Status.INFEASIBLE:
            return InfeasibleError(f"the bounds cannot be met on axis {'xyz'[axis]} (the bounded QP is infeasible)")
        return SolverError(
            f"the bounded QP did not converge on axis {'xyz'[axis]} ({code.message}); try fewer spans or looser bounds"
        )
    if not np.all(np.isfinite(np.asarray(sol.x))):
        return SolverError(
            "the minimum-jerk solve returned non-finite control points; the problem is badly "
            "conditioned (try fewer spans, a larger w_g, or longer segment times)"
        )
    return None
