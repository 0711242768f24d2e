"""The bounded band QP in the interior point's units (:mod:`jaxcalli.qp.interior`): pinned control
points out of the rows, the objective divided by ``sigma`` (the mean free diagonal), and its value
at any point computed without cancellation."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array, lax

from .band_rows import BandRows, row_columns
from .banded import BandedQP, factor_solve, factorise, hessian_matvec, pinned_system, value_at

__all__ = ["IPMProblem", "objective_value", "prepare_problem"]


class IPMProblem(NamedTuple):
    """The scaled bounded QP that the interior point and its polish work on (:func:`prepare_problem`)."""

    band: Array  # (n, 4) scaled reduced Hessian band (identity on pinned rows), or (2, n, 4) grouped
    q: Array  # (n, d) scaled linear term
    rows: BandRows  # pinned columns zeroed
    lo: Array  # (r, d) scaled, shifted; -inf-free (masked)
    hi: Array
    has_lo: Array  # (r, d) bool
    has_hi: Array
    value_u: Array  # () the unbounded optimal value, scaled (a lower bound of the optimum's)
    x_u: Array  # (n, d) the unbounded optimum


def prepare_problem(data: BandedQP, rows: BandRows, lower: Array, upper: Array) -> tuple[IPMProblem, Array]:
    """Pinned columns out of the rows (bounds shifted), objective scaled: ``(problem, sigma)``."""
    reduced, rhs = pinned_system(data)
    free = ~data.pinned
    diagonal = reduced[:, 0] if reduced.ndim == 2 else jnp.mean(reduced[..., 0], axis=0)  # grouped: their mean
    sigma = jnp.sum(jnp.where(free, diagonal, 0.0)) / jnp.maximum(jnp.sum(free.astype(reduced.dtype)), 1.0)
    cols = row_columns(rows)
    pinned_cols = data.pinned[cols]  # (r, 3)
    offset = jnp.einsum("rj,rjd->rd", jnp.where(pinned_cols, rows.coef, 0.0), data.x_pinned[cols])
    rows_eff = rows._replace(coef=jnp.where(pinned_cols, 0.0, rows.coef))
    has_lo, has_hi = jnp.isfinite(lower), jnp.isfinite(upper)
    # The unbounded optimum and its value (SI, from 1/2 x^T P x + q^T x + c: the cancellation costs
    # about eps * c), floored by that rounding: the scale of the gap test (see _value).
    x_u = lax.stop_gradient(factor_solve(factorise(reduced), rhs))
    value_u = lax.stop_gradient(jnp.maximum(value_at(data, x_u), 1e-13 * jnp.abs(data.c)) / sigma)
    p = IPMProblem(
        reduced / sigma,
        -rhs / sigma,
        rows_eff,
        jnp.where(has_lo, lower - offset, 0.0),
        jnp.where(has_hi, upper - offset, 0.0),
        has_lo,
        has_hi,
        jnp.maximum(value_u, 1e-300),
        x_u,
    )
    return p, sigma


def objective_value(p: IPMProblem, x: Array) -> Array:
    """``()`` the (scaled) objective at ``x`` as ``f(x_u) + 1/2 (x - x_u)^T P (x - x_u)``: no
    cancellation against the constant, accurate relative to ``f(x)`` however small it is."""
    dx = x - p.x_u
    return p.value_u + 0.5 * jnp.sum(dx * hessian_matvec(p.band, dx))
