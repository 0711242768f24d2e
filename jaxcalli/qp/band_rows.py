"""The bound rows of the bounded QP in band form: each row of ``L_u`` (``K_u``) touches three
consecutive control points, so ``C x``, ``C^T z`` and ``C^T D C`` cost ``O(n)`` (no dense matrix).
Used by the interior-point method (:mod:`jaxcalli.qp.interior`) and its checks."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..spline import derivative_maps_unit
from .banded import BAND

__all__ = ["BandRows", "band_rows", "row_columns", "rows_gram_band", "rows_matvec", "rows_rmatvec"]


class BandRows(NamedTuple):
    """Bound rows with at most three non-zeros each, on consecutive columns.

    Attributes:
        coef: ``(r, 3)`` coefficients of row ``i`` on columns ``col0[i] .. col0[i] + 2``.
        col0: ``(r,)`` int32 first column of each row.
    """

    coef: Array
    col0: Array


@functools.lru_cache(maxsize=64)
def _rows_numpy(spans: int, velocity: bool) -> tuple[np.ndarray, np.ndarray]:
    vel, acc = derivative_maps_unit(spans)
    coef, col0 = [], []
    for i in range(1, spans):  # acceleration control points 1 .. m - 1 (0 and m are fixed by the rest boundary)
        coef.append(acc[i, i : i + 3])
        col0.append(i)
    if velocity:
        for i in range(2, spans):  # velocity control points 2 .. m - 1
            coef.append(np.concatenate([vel[i, i : i + 2], [0.0]]))
            col0.append(i)
    out = (np.asarray(coef, dtype=np.float64), np.asarray(col0, dtype=np.int32))
    for a in out:
        a.setflags(write=False)
    return out


def band_rows(spans: int, velocity: bool = False) -> BandRows:
    """The unit bound rows of :func:`jaxcalli.qp.bounded.bound_rows` in :class:`BandRows` form."""
    coef, col0 = _rows_numpy(int(spans), bool(velocity))
    return BandRows(jnp.asarray(coef), jnp.asarray(col0))


def row_columns(rows: BandRows) -> Array:
    return rows.col0[:, None] + jnp.arange(3, dtype=rows.col0.dtype)[None, :]  # (r, 3)


def rows_matvec(rows: BandRows, x: Array) -> Array:
    """``C x``: ``(r, d)`` for ``x`` ``(n, d)``."""
    return jnp.einsum("rj,rjd->rd", rows.coef, x[row_columns(rows)])


def rows_rmatvec(rows: BandRows, z: Array, n: int) -> Array:
    """``C^T z``: ``(n, d)`` for ``z`` ``(r, d)``."""
    contrib = rows.coef[:, :, None] * z[:, None, :]  # (r, 3, d)
    return jnp.zeros((n, z.shape[1]), z.dtype).at[row_columns(rows)].add(contrib)


def rows_gram_band(rows: BandRows, weights: Array, n: int) -> Array:
    """Lower band ``(d, n, 4)`` of ``C^T diag(weights[:, a]) C`` for each axis ``a`` (``weights`` ``(r, d)``)."""
    cols = row_columns(rows)
    j_idx, k_idx = np.tril_indices(3)
    target_rows = cols[:, j_idx]  # (r, 6) row index of entry (j, k), j >= k
    target_cols = jnp.broadcast_to(jnp.asarray(j_idx - k_idx, cols.dtype)[None, :], target_rows.shape)
    products = rows.coef[:, j_idx] * rows.coef[:, k_idx]  # (r, 6)
    contrib = products[:, :, None] * weights[:, None, :]  # (r, 6, d)
    band = jnp.zeros((n, BAND + 1, weights.shape[1]), weights.dtype).at[target_rows, target_cols].add(contrib)
    return jnp.moveaxis(band, 2, 0)
