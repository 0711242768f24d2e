"""Projections onto the feasible segment durations (free or fixed total time): in the descent's
diagonal metric by sorting (:func:`project`), and L-BFGS's Euclidean one onto the capped plane by
a scalar Newton iteration (:func:`project_plane`)."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array, lax

__all__ = ["FLOOR_RTOL", "project", "project_plane"]

FLOOR_RTOL = 1e-10
"""A duration within this (relative) of the floor ``min_segment_time`` is at the floor (the active
set of L-BFGS and the KKT residual; a hold there is left as it is by the start)."""


def project(y: Array, metric: Array, mask: Array, mode: str, t_min: float, total: Array) -> Array:
    """Projection onto the feasible durations in the diagonal metric ``sum (x - y)^2 / metric``.

    ``mode="free"``: ``{x >= t_min}``, i.e. ``max(t_min, y)``. ``mode="fixed"``: the capped simplex
    ``{x >= t_min, sum x = total}``: ``x = max(t_min, y - tau metric)`` with the ``tau`` that makes the
    sum exact, found exactly by sorting the breakpoints (``O(S log S)``). Padded segments
    (``mask`` False) stay at 0.
    """
    m = jnp.asarray(mask, bool)
    if mode == "free":
        return jnp.where(m, jnp.maximum(t_min, y), 0.0)
    mf = m.astype(y.dtype)
    d = jnp.where(m, metric, 0.0)
    yv = jnp.where(m, y, 0.0)
    safe_d = jnp.where(m, metric, 1.0)
    tau = jnp.where(m, (yv - t_min) / safe_d, -jnp.inf)  # x_i leaves the floor for tau < tau_i
    order = jnp.argsort(tau)
    tau_s, y_s, d_s, m_s = tau[order], yv[order], d[order], mf[order]
    # For tau in (tau_s[k-1], tau_s[k]]: sorted entries < k are at the floor, entries >= k are free.
    floor_before = jnp.cumsum(m_s * t_min) - m_s * t_min
    y_from = jnp.sum(y_s) - (jnp.cumsum(y_s) - y_s)
    d_from = jnp.sum(d_s) - (jnp.cumsum(d_s) - d_s)
    h = floor_before + y_from - tau_s * d_from  # sum at tau = tau_s[k]; decreasing in k
    h = jnp.where(m_s > 0, h, jnp.inf)
    k = jnp.argmax(h <= total)  # first breakpoint where the sum drops to the total
    tau_star = (floor_before[k] + y_from[k] - total) / d_from[k]
    return jnp.where(m, jnp.maximum(t_min, yv - tau_star * d), 0.0)


def project_plane(y: Array, a: Array, lower: Array, mask: Array, total: Array, iterations: int = 64) -> Array:
    """``argmin |x - y|^2`` s.t. ``x >= lower``, ``a . x = total`` (``a > 0``; masked entries 0).

    ``x = max(lower, y - tau a)``; ``h(tau) = a . x(tau) - total`` is convex, decreasing and
    piecewise linear, and ``h >= 0`` where every entry is free, so Newton's method from there
    climbs monotonically to the root and stops exactly after finitely many steps.
    """
    a = jnp.where(mask, a, 0.0)
    y = jnp.where(mask, y, 0.0)
    lower = jnp.where(mask, lower, 0.0)
    tau0 = (jnp.sum(a * y) - total) / jnp.sum(a * a)

    def h_and_slope(tau):
        x = jnp.maximum(lower, y - tau * a)
        free = (y - tau * a > lower) & mask
        return jnp.sum(a * x) - total, jnp.sum(jnp.where(free, a * a, 0.0))

    def cond(c):
        k, tau, h, slope = c
        return (k < iterations) & (h > 1e-15 * total) & (slope > 0)

    def body(c):
        k, tau, h, slope = c
        tau = tau + h / slope
        return (k + 1, tau, *h_and_slope(tau))

    _, tau, _, _ = lax.while_loop(cond, body, (0, tau0, *h_and_slope(tau0)))
    return jnp.where(mask, jnp.maximum(lower, y - tau * a), 0.0)
