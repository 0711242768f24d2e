"""The active-set polish of the interior point (:mod:`jaxcalli.qp.interior`): the equality QP on the
rows read off as active, by the method of multipliers on the band factor structure, with
primal-dual corrections of the set; exact to rounding when it is accepted."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array, lax

from .band_rows import rows_gram_band, rows_matvec, rows_rmatvec
from .banded import axes_cholesky, axes_matvec, axes_solve, per_axis
from .interior_problem import IPMProblem

__all__ = ["POLISH_ROUNDS", "POLISH_STEPS", "RHO", "augmented_lagrangian", "polish", "polish_on"]

RHO = 1e2
"""Penalty of the active rows in the polish (scaled units: unit rows, unit mean diagonal)."""

POLISH_STEPS = 30
"""Augmented-Lagrangian steps of the polish and of its tangent (each a pair of band sweeps)."""

POLISH_ROUNDS = 4
"""Active-set corrections of the polish (each one band factor per axis)."""


def augmented_lagrangian(p: IPMProblem, weights: Array, target: Array, rhs: Array, z: Array, steps: int):
    """Solve ``min 1/2 x^T P x + (-rhs)^T x`` s.t. ``C_A x = target`` on the rows where ``weights > 0``, by the
    method of multipliers with penalty ``weights``: ``(P + C^T W C) x = rhs - C^T z + C^T W target``,
    ``z <- z + W (C x - target)``, ``steps`` times (``lax.fori_loop``). Each ``x`` is a correction of the
    last one by the residual of that system (iterative refinement), so the answer is exact to the
    rounding of the products, not of the factor: ``P + rho C^T C`` is far worse conditioned than ``P``.
    Returns ``(x, z)``."""
    n = p.q.shape[0]
    bands = per_axis(p.band) + rows_gram_band(p.rows, weights, n)
    factors = axes_cholesky(bands)
    shift = rhs + rows_rmatvec(p.rows, weights * target, n)

    def step(_, carry):
        x, z = carry
        residual = shift - rows_rmatvec(p.rows, z, n) - axes_matvec(bands, x)
        x = x + axes_solve(factors, residual)
        return x, z + weights * (rows_matvec(p.rows, x) - target)

    return lax.fori_loop(0, steps, step, (jnp.zeros_like(rhs), z))


def polish_on(p: IPMProblem, active: Array, z: Array):
    """The equality QP on ``active`` (method of multipliers); ``(x, z, ok, corrected active set)``."""
    upper, lower = active > 0, active < 0
    target = jnp.where(upper, p.hi, jnp.where(lower, p.lo, 0.0))
    weights = jnp.where(upper | lower, RHO, 0.0)
    x, z = augmented_lagrangian(p, weights, target, -p.q, jnp.where(upper | lower, z, 0.0), POLISH_STEPS)
    Cx = rows_matvec(p.rows, x)
    scale_p = 1.0 + jnp.max(
        jnp.maximum(jnp.where(p.has_lo, jnp.abs(p.lo), 0.0), jnp.where(p.has_hi, jnp.abs(p.hi), 0.0)), axis=0, keepdims=True
    )
    scale_z = 1.0 + jnp.max(jnp.abs(z), axis=0, keepdims=True)
    below = p.has_lo & ~lower & (Cx < p.lo - 1e-11 * scale_p)
    above = p.has_hi & ~upper & (Cx > p.hi + 1e-11 * scale_p)
    wrong = (upper & (z < -1e-10 * scale_z)) | (lower & (z > 1e-10 * scale_z))
    on_set = jnp.max(jnp.where(upper | lower, jnp.abs(Cx - target), 0.0), axis=0) <= 1e-12 * scale_p[0]
    ok = on_set & ~jnp.any(below | above | wrong, axis=0) & jnp.all(jnp.isfinite(x), axis=0)
    corrected = jnp.where(above, 1, jnp.where(below, -1, jnp.where(wrong, 0, active))).astype(active.dtype)
    return x, z, ok, corrected


def polish(p: IPMProblem, active: Array, z: Array):
    """The exact solution on the active set read off the interior point, and whether it is optimal there.

    The set read off (``z > s``) can miss weakly active rows; each round adds the rows the last
    solution violates and drops those whose multiplier has the wrong sign (a primal-dual
    active-set step), for at most :data:`POLISH_ROUNDS` rounds."""

    def round_(_, carry):
        active, z, x, ok = carry
        x_new, z_new, ok_new, corrected = polish_on(p, active, z)
        take = (~ok)[None, :]  # axes already solved keep their answer
        return (jnp.where(take, corrected, active), jnp.where(take, z_new, z), jnp.where(take, x_new, x), ok | ok_new)

    d = active.shape[1]
    init = (active, z, jnp.zeros_like(p.x_u), jnp.zeros((d,), bool))
    active, z, x, ok = lax.fori_loop(0, POLISH_ROUNDS, round_, init)
    return x, z, ok, active
