"""Sums of ``4 x 4`` blocks on consecutive control points as a lower band (the storage of
:mod:`jaxcalli.qp.banded`: ``band[i, d] = P[i, i - d]``): the fit term's ``H^T W H`` (one block per
waypoint, :func:`outer_band`) and the tracking term's blocks (one per span, :func:`span_band`,
:mod:`jaxcalli.qp.tip`) are assembled here."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..spline import DEGREE

__all__ = ["LOWER_COLS", "LOWER_ROWS", "outer_band", "span_band"]

BAND = DEGREE

LOWER_ROWS, LOWER_COLS = np.tril_indices(BAND + 1)
"""The entries ``(a, b)``, ``a >= b``, of a ``4 x 4`` block's lower triangle, in the order of the ``10``
columns of :func:`span_band`'s blocks."""


def outer_band(first: Array, left: Array, right: Array, n: int) -> Array:
    """``(n, 4)`` lower band of ``sum_k left_k right_k^T`` placed at control points ``first_k .. first_k + 3``
    (``first`` ``(K,)``, ``left``, ``right`` ``(K, 4)``): entry ``(j + a, j + b)``, ``a >= b``, goes to
    ``band[j + a, a - b]``."""
    return _scatter_band(first, left[:, LOWER_ROWS] * right[:, LOWER_COLS], n)


def span_band(blocks: Array, n: int) -> Array:
    """``(n, 4)`` lower band of the sum of one symmetric block per span, block ``j`` on control points
    ``j .. j + 3``: ``blocks`` ``(m, 10)`` their lower entries (:data:`LOWER_ROWS`, :data:`LOWER_COLS`),
    ``m <= n - 3``. Entry ``(a, b)`` of block ``j`` goes to ``band[j + a, a - b]``: ten shifted columns
    summed, no scatter (on the CPU a scatter into the band costs about twice as much)."""
    padded = jnp.concatenate([blocks, jnp.zeros((n - blocks.shape[0], blocks.shape[1]), blocks.dtype)])
    cols = [jnp.zeros((n,), blocks.dtype) for _ in range(BAND + 1)]
    for k, (a, b) in enumerate(zip(LOWER_ROWS, LOWER_COLS)):
        cols[a - b] = cols[a - b] + jnp.concatenate([jnp.zeros((a,), blocks.dtype), padded[: n - a, k]])
    return jnp.stack(cols, axis=-1)


def _scatter_band(first: Array, contrib: Array, n: int) -> Array:
    """``contrib`` ``(K, 10)``, the lower entries ``(a, b)`` (:data:`LOWER_ROWS`, :data:`LOWER_COLS`)
    of the blocks at ``first`` ``(K,)``, summed into a lower band ``(n, 4)``."""
    rows = first[:, None] + jnp.asarray(LOWER_ROWS, dtype=first.dtype)[None, :]
    cols = jnp.broadcast_to(jnp.asarray(LOWER_ROWS - LOWER_COLS, dtype=first.dtype)[None, :], rows.shape)
    return jnp.zeros((n, BAND + 1), contrib.dtype).at[rows, cols].add(contrib)
