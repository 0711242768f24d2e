"""Sums of ``4 x 4`` blocks on consecutive control points as a lower band (the storage of
:mod:`jaxcalli.qp.banded`: ``band[i, d] = P[i, i - d]``): the fit term's ``H^T W H`` and the tracking
term's blocks (:mod:`jaxcalli.qp.tip`) are assembled here."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..spline import DEGREE

__all__ = ["block_band", "outer_band"]

BAND = DEGREE


def outer_band(first: Array, left: Array, right: Array, n: int) -> Array:
    """``(n, 4)`` lower band of ``sum_k left_k right_k^T`` placed at control points ``first_k .. first_k + 3``
    (``first`` ``(K,)``, ``left``, ``right`` ``(K, 4)``): entry ``(j + a, j + b)``, ``a >= b``, goes to
    ``band[j + a, a - b]``."""
    a_idx, b_idx = np.tril_indices(BAND + 1)
    return _scatter_band(first, left[:, a_idx] * right[:, b_idx], n)


def block_band(first: Array, blocks: Array, n: int) -> Array:
    """``(n, 4)`` lower band of the sum of symmetric ``blocks`` ``(K, 4, 4)``, block ``k`` on control
    points ``first_k .. first_k + 3``."""
    a_idx, b_idx = np.tril_indices(BAND + 1)
    return _scatter_band(first, blocks[:, a_idx, b_idx], n)


def _scatter_band(first: Array, contrib: Array, n: int) -> Array:
    """``contrib`` ``(K, 10)``, the lower entries ``(a, b)`` (``np.tril_indices(4)`` order) of the
    blocks at ``first`` ``(K,)``, summed into a lower band ``(n, 4)``."""
    a_idx, b_idx = np.tril_indices(BAND + 1)
    rows = first[:, None] + jnp.asarray(a_idx, dtype=first.dtype)[None, :]
    cols = jnp.broadcast_to(jnp.asarray(a_idx - b_idx, dtype=first.dtype)[None, :], rows.shape)
    return jnp.zeros((n, BAND + 1), contrib.dtype).at[rows, cols].add(contrib)
