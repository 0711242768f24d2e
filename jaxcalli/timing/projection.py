"""Projection onto the feasible segment durations (free or fixed total time)."""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

__all__ = ["project"]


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
