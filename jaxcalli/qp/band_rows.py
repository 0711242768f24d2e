"""The bound rows of the bounded QP in band form, and the bounds in the rows' units.

The rows are the acceleration control points ``1 .. m - 1`` (rows of ``L_u``; 0 and ``m`` are fixed
by the rest boundary), then, with ``velocity``, the velocity control points ``2 .. m - 1`` (rows of
``K_u``). Each touches three consecutive control points, so ``C x``, ``C^T z`` and ``C^T D C`` cost
``O(n)`` (no dense matrix). In SI units the rows are ``alpha**2 L_u`` and ``alpha K_u`` with
``alpha = m / T``; the solvers keep the unit rows and divide the bounds instead
(:func:`scaled_bounds`): the only place the total time enters the constraints.

Padding (for :mod:`jaxcalli.batched`): rows built for ``m`` spans padded to ``m_b`` have
``m_b - m`` empty rows after each block (zero coefficients, ``kind = -1``), whose bounds are
infinite, so they never bind and their multipliers are zero.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..spline import derivative_maps_unit
from .banded import BAND

__all__ = ["BandRows", "band_rows", "dense_rows", "row_columns", "rows_gram_band", "rows_matvec", "rows_rmatvec", "scaled_bounds"]

ACCELERATION, VELOCITY, EMPTY = 0, 1, -1
"""Row kinds."""


class BandRows(NamedTuple):
    """Bound rows with at most three non-zeros each, on consecutive columns.

    Attributes:
        coef: ``(r, 3)`` coefficients of row ``i`` on columns ``col0[i] .. col0[i] + 2`` (unit rows).
        col0: ``(r,)`` int32 first column of each row.
        power: ``(r,)`` the power of ``alpha = m / T`` that turns the unit row into SI units
            (2 acceleration, 1 velocity, 0 empty).
        kind: ``(r,)`` int8 :data:`ACCELERATION`, :data:`VELOCITY` or :data:`EMPTY` (padding).
    """

    coef: Array
    col0: Array
    power: Array
    kind: Array


@functools.lru_cache(maxsize=256)
def _rows_numpy(spans: int, velocity: bool, padded: int) -> tuple[np.ndarray, ...]:
    vel, acc = derivative_maps_unit(spans)
    coef, col0, power, kind = [], [], [], []

    def block(rows, first, last, width, p, k):
        for i in range(first, last):  # control points first .. last - 1
            coef.append(np.concatenate([rows[i, i : i + width], np.zeros(3 - width)]))
            col0.append(i)
            power.append(p)
            kind.append(k)
        for _ in range(padded - spans):
            coef.append(np.zeros(3))
            col0.append(0)
            power.append(0.0)
            kind.append(EMPTY)

    block(acc, 1, spans, 3, 2.0, ACCELERATION)
    if velocity:
        block(vel, 2, spans, 2, 1.0, VELOCITY)
    out = (
        np.asarray(coef, np.float64).reshape(-1, 3),
        np.asarray(col0, np.int32),
        np.asarray(power, np.float64),
        np.asarray(kind, np.int8),
    )
    for a in out:
        a.setflags(write=False)
    return out


def band_rows(spans: int, velocity: bool = False, padded: int | None = None, *, numpy: bool = False) -> BandRows:
    """The unit bound rows of ``spans`` spans (velocity rows if ``velocity``), padded to ``padded`` spans.

    ``numpy=True`` returns read-only host arrays (for stacking a batch), else JAX arrays.
    """
    padded = spans if padded is None else padded
    if padded < spans:
        raise ValueError(f"padded span count {padded} is below the real one {spans}")
    coef, col0, power, kind = _rows_numpy(int(spans), bool(velocity), int(padded))
    if numpy:
        return BandRows(coef, col0, power, kind)  # type: ignore[arg-type]  # host arrays, for stacking
    return BandRows(jnp.asarray(coef), jnp.asarray(col0), jnp.asarray(power), jnp.asarray(kind))


def dense_rows(rows: BandRows, n: int) -> np.ndarray:
    """``(r, n)`` the rows as a dense host matrix (for the dense solvers and the tests)."""
    coef, col0 = np.asarray(rows.coef), np.asarray(rows.col0)
    out = np.zeros((coef.shape[0], n))
    for j in range(3):
        cols = col0 + j
        keep = cols < n
        out[np.flatnonzero(keep), cols[keep]] += coef[keep, j]
    return out


def scaled_bounds(bounds, rows: BandRows, spans: Array, duration: Array) -> tuple[Array, Array, Array]:
    """``(lower, upper, row_scale)``: the bounds of :class:`~jaxcalli.bounds.Bounds` on each unit row
    ``(r, 3)`` (``±inf`` for none and on empty rows), and ``row_scale`` ``(r,)`` = ``alpha**power``
    (``alpha = spans / duration``; ``spans`` may be traced). Differentiable in ``bounds`` and ``duration``."""
    row_scale = (jnp.asarray(spans, duration.dtype) / duration) ** rows.power
    kind = rows.kind[:, None]

    def scaled(acc, vel, empty):
        b = jnp.where(kind == ACCELERATION, acc[None, :], jnp.where(kind == VELOCITY, vel[None, :], empty))
        finite = jnp.isfinite(b)  # no bound: kept infinite, out of the derivative (inf * 0 would be NaN)
        return jnp.where(finite, jnp.where(finite, b, 0.0) / row_scale[:, None], b)

    lower = scaled(bounds.accel_lower, bounds.velocity_lower, -jnp.inf)
    upper = scaled(bounds.accel_upper, bounds.velocity_upper, jnp.inf)
    return lower, upper, row_scale


def row_columns(rows: BandRows) -> Array:
    """``(r, 3)`` the columns each row touches."""
    return rows.col0[:, None] + jnp.arange(3, dtype=rows.col0.dtype)[None, :]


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
