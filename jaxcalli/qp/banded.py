"""The minimum-jerk QP in band form, solved by a banded Cholesky factorisation in JAX.

A cubic B-spline basis function overlaps its three neighbours on each side, so the Hessian
``P = 2 (w_g G + H^T W H)`` of :mod:`jaxcalli.objective` is banded with half-bandwidth 3. The
equality constraints only fix control points, so the QP is solved by elimination (the paper's
eq. 38-43): pinned control points are moved to the right-hand side, their rows and columns are
replaced by the identity, and the remaining symmetric positive definite band system is factorised
by a banded Cholesky (``lax.scan`` over rows, 3 neighbours each): ``O(n)`` work and memory instead
of the ``O(n^3)`` dense LU of the KKT matrix.

Differentiation: the factor is computed under ``stop_gradient`` and the solve is wrapped in
``lax.custom_linear_solve``, so ``jax.grad`` differentiates the linear system implicitly
(``dx = -P^{-1} (dP x + dq)``) and the backward pass reuses the same factor: one more pair of
triangular sweeps, no differentiation through the sweeps.

Padding (for :mod:`jaxcalli.batch`): the data are built from *tables* that depend on the real
span count ``m`` but have the padded size ``m_b >= m``; ``m`` itself may be a traced value. Control
points ``n = m + 3 .. m_b + 2`` are pinned to zero, and padded waypoints (weight 0, at the end
time) contribute exactly zero, so the real part of the solution is computed by the same
arithmetic as without padding.

Band storage: ``band[i, d] = P[i, i - d]`` for ``d = 0..3`` (zero where ``i - d < 0``).

Axes: the three axes share one Hessian ``(n, 4)`` unless the QP carries the tracking term
(:mod:`jaxcalli.qp.tip`, on x and y only); then ``band`` is ``(2, n, 4)``, the band of x and y (with
the term) and that of z (without), and every product, factor and solve here runs per group of
axes (:data:`AXIS_GROUPS`; :func:`hessian_matvec`, :func:`factorise`, :func:`factor_solve`): two
factors, not three. Without the term the shared band's program is today's, bit for bit.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array, lax

from ..objective import MinJerkProblem, jerk_integral
from ..spline import DEGREE, jerk_gram_band_unit, locate, span_coefficients
from .band_sums import outer_band
from .solution import QPSolution, solved
from .tip import TRACKED_AXES, Tracking, tip_error, tracking_band

__all__ = [
    "AXIS_GROUPS",
    "BAND",
    "BandedQP",
    "axes_cholesky",
    "axes_matvec",
    "axes_solve",
    "SplineTables",
    "band_cholesky",
    "band_matvec",
    "band_solve",
    "banded_qp",
    "boundary_rows",
    "factor_solve",
    "factorise",
    "hessian_matvec",
    "per_axis",
    "objective_at",
    "solve_banded",
    "spline_tables",
    "tables_numpy",
    "value_at",
    "waypoint_basis",
]

BAND = DEGREE
"""Half-bandwidth of the Hessian of a cubic B-spline fit."""


class SplineTables(NamedTuple):
    """Constants of an ``m``-span clamped cubic spline, padded to ``m_b`` spans.

    Attributes:
        spans: ``()`` the real span count ``m`` (an integer array; may be traced).
        coefficients: ``(m_b, 4, 4)`` :func:`~jaxcalli.spline.span_coefficients` of ``m`` spans,
            zero for spans ``>= m``.
        gram: ``(m_b + 3, 4)`` band of the unit jerk Gram matrix (``u`` units), zero past ``m + 3``.
    """

    spans: Array
    coefficients: Array
    gram: Array


@functools.lru_cache(maxsize=256)
def tables_numpy(spans: int, padded: int) -> tuple[np.ndarray, np.ndarray]:
    """Read-only numpy ``(coefficients, gram)`` of :class:`SplineTables` (cached per ``(m, m_b)``)."""
    coeffs = np.zeros((padded, 4, 4))
    coeffs[:spans] = span_coefficients(spans)
    n = spans + DEGREE
    gram = np.zeros((padded + DEGREE, BAND + 1))
    gram[:n] = jerk_gram_band_unit(spans)  # O(m): no dense Gram, whatever the size
    coeffs.setflags(write=False)
    gram.setflags(write=False)
    return coeffs, gram


def spline_tables(spans: int, padded: int | None = None) -> SplineTables:
    """:class:`SplineTables` for ``spans`` spans padded to ``padded`` (default no padding)."""
    padded = spans if padded is None else padded
    if padded < spans:
        raise ValueError(f"padded span count {padded} is below the real one {spans}")
    coeffs, gram = tables_numpy(int(spans), int(padded))
    return SplineTables(spans=jnp.asarray(spans, jnp.int32), coefficients=jnp.asarray(coeffs), gram=jnp.asarray(gram))


class BandedQP(NamedTuple):
    """The QP ``min 1/2 x^T P x + q^T x + c`` with pinned control points, ``P`` in band form.

    Attributes:
        band: ``(n, 4)`` lower band of ``P`` (shared by the axes), or ``(2, n, 4)`` those of x and
            y, and of z (with the tracking term: :data:`AXIS_GROUPS`).
        q: ``(n, 3)`` linear term.
        c: ``()`` constant (so the value is the true objective ``J``).
        pinned: ``(n,)`` True for control points fixed to ``x_pinned`` (boundary and padding).
        x_pinned: ``(n, 3)`` their values (zero elsewhere).
    """

    band: Array
    q: Array
    c: Array
    pinned: Array
    x_pinned: Array


def _shift_down(a: Array, k: int) -> Array:
    """``out[i] = a[i - k]`` (zero for ``i < k``)."""
    if k == 0:
        return a
    pad = jnp.zeros((k,) + a.shape[1:], a.dtype)
    return jnp.concatenate([pad, a[:-k]], axis=0)


def _shift_up(a: Array, k: int) -> Array:
    """``out[i] = a[i + k]`` (zero past the end)."""
    if k == 0:
        return a
    pad = jnp.zeros((k,) + a.shape[1:], a.dtype)
    return jnp.concatenate([a[k:], pad], axis=0)


def band_matvec(band: Array, v: Array) -> Array:
    """``P v`` for the symmetric band ``band`` ``(n, 4)`` and ``v`` ``(n, d)``."""
    out = band[:, 0:1] * v
    for d in range(1, BAND + 1):
        col = band[:, d : d + 1]
        out = out + col * _shift_down(v, d)  # P[i, i-d] v[i-d]
        out = out + _shift_up(col, d) * _shift_up(v, d)  # P[i+d, i] v[i+d]
    return out


def band_cholesky(band: Array) -> Array:
    """Lower band ``(n, 4)`` of the Cholesky factor ``L`` (``P = L L^T``) of an SPD band matrix."""
    dtype = band.dtype
    one = jnp.zeros((BAND + 1,), dtype).at[0].set(1.0)

    def step(prev, a):
        # prev[k] = band row i-1-k of L: prev[k][e] = L[i-1-k, i-1-k-e].
        r1, r2, r3 = prev[0], prev[1], prev[2]
        l3 = a[3] / r3[0]
        l2 = (a[2] - l3 * r2[1]) / r2[0]
        l1 = (a[1] - l3 * r1[2] - l2 * r1[1]) / r1[0]
        l0 = jnp.sqrt(a[0] - l3 * l3 - l2 * l2 - l1 * l1)
        row = jnp.stack([l0, l1, l2, l3])
        return jnp.stack([row, r1, r2]), row

    init = jnp.stack([one, one, one])
    _, rows = lax.scan(step, init, band)
    return rows


def band_solve(factor: Array, rhs: Array) -> Array:
    """Solve ``L L^T x = rhs`` for the band factor of :func:`band_cholesky`; ``rhs`` ``(n, d)``.

    ``factor`` may carry trailing axes ``(n, 4, ...)`` that broadcast against ``rhs``'s (one factor
    per axis: :func:`axes_solve`)."""
    zero = jnp.zeros((BAND,) + rhs.shape[1:], rhs.dtype)

    def fwd(prev, inputs):
        l, r = inputs  # prev[k] = y[i-1-k]
        y = (r - l[1] * prev[0] - l[2] * prev[1] - l[3] * prev[2]) / l[0]
        return jnp.stack([y, prev[0], prev[1]]), y

    _, y = lax.scan(fwd, zero, (factor, rhs))
    # upper[i, d] = L[i + d, i]
    upper = jnp.stack([factor[:, 0]] + [_shift_up(factor[:, d], d) for d in range(1, BAND + 1)], axis=1)

    def bwd(nxt, inputs):
        u, yi = inputs  # nxt[k] = x[i+1+k]
        x = (yi - u[1] * nxt[0] - u[2] * nxt[1] - u[3] * nxt[2]) / u[0]
        return jnp.stack([x, nxt[0], nxt[1]]), x

    _, x = lax.scan(bwd, zero, (upper, y), reverse=True)
    return x


def axes_solve(factors: Array, rhs: Array) -> Array:
    """Solve one band system per axis: ``factors`` ``(d, n, 4)`` (:func:`axes_cholesky`; ``d = 1``
    broadcasts over the axes), ``rhs`` ``(n, 3)`` or ``(n, ..., 3)`` (several right-hand sides per
    axis, the axes last).

    One pair of :func:`band_solve` sweeps for every axis at once, the factors broadcast along the
    last axis (timed by hand on 光 on the CPU, issue 21: a ``vmap`` over the axes 33.8 against
    29.7 us; a scan per group of axes with the tracking term 70 against 30 us)."""
    L = jnp.moveaxis(factors, 0, -1)  # (n, 4, d)
    return band_solve(L.reshape(L.shape[:2] + (1,) * (rhs.ndim - 2) + L.shape[-1:]), rhs)


def axes_cholesky(bands: Array) -> Array:
    """``(d, n, 4)`` :func:`band_cholesky` of each band of ``bands`` ``(d, n, 4)``: one ``lax.scan``
    each (timed by hand on 光 on the CPU, issue 21: a ``vmap``-ed scan 246 against 82 us for the
    three axes)."""
    return jnp.stack([band_cholesky(b) for b in bands])


def axes_matvec(bands: Array, v: Array) -> Array:
    """One band matrix per axis times ``v``: ``bands`` ``(d, n, 4)``, ``v`` ``(n, d)``."""
    return jax.vmap(lambda b, x: band_matvec(b, x[:, None])[:, 0], in_axes=(0, 1), out_axes=1)(bands, v)


AXIS_GROUPS = ((0, TRACKED_AXES), (TRACKED_AXES, 3))
"""The axes of each band of a grouped ``(2, n, 4)`` band: x and y (with the tracking term), then z."""


def _by_group(fn, band: Array, v: Array) -> Array:
    """``fn(band_g, v[..., axes of g])`` for each group, joined along the axes (the last axis of ``v``)."""
    return jnp.concatenate([fn(b, v[..., lo:hi]) for b, (lo, hi) in zip(band, AXIS_GROUPS)], axis=-1)


def hessian_matvec(band: Array, v: Array) -> Array:
    """``P v`` for a shared band ``(n, 4)`` or grouped bands ``(2, n, 4)``; ``v`` ``(n, 3)``."""
    return band_matvec(band, v) if band.ndim == 2 else _by_group(band_matvec, band, v)


def factorise(band: Array) -> Array:
    """:func:`band_cholesky` of a shared band ``(n, 4)`` or of each grouped band ``(2, n, 4)``
    (:func:`axes_cholesky`)."""
    return band_cholesky(band) if band.ndim == 2 else axes_cholesky(band)


def factor_solve(factor: Array, rhs: Array) -> Array:
    """Solve with :func:`factorise`'s factor (shared or grouped); ``rhs`` ``(n, 3)``, or ``(n, ..., 3)``
    (several right-hand sides per axis, the axes last)."""
    return band_solve(factor, rhs) if factor.ndim == 2 else axes_solve(per_axis(factor), rhs)


def per_axis(band: Array) -> Array:
    """``(1, n, 4)`` for a shared band (broadcast over the axes), ``(3, n, 4)`` one per axis for grouped bands."""
    if band.ndim == 2:
        return band[None]
    return jnp.concatenate([jnp.broadcast_to(b, (hi - lo,) + b.shape) for b, (lo, hi) in zip(band, AXIS_GROUPS)])


def pinned_system(data: BandedQP) -> tuple[Array, Array]:
    """Band (shared or per axis) and right-hand side of the system in the free control points
    (pinned ones: identity)."""
    free = ~data.pinned
    band = data.band
    cols = []
    for d in range(BAND + 1):
        both = free & _shift_down(free, d) if d else free
        col = jnp.where(both, band[..., d], 0.0)
        if d == 0:
            col = jnp.where(free, col, 1.0)
        cols.append(col)
    reduced = jnp.stack(cols, axis=-1)
    rhs = -(data.q + hessian_matvec(band, data.x_pinned))
    rhs = jnp.where(free[:, None], rhs, data.x_pinned)
    return reduced, rhs


def value_at(data: BandedQP, x: Array) -> Array:
    """``()`` objective ``sum_axes (1/2 x^T P x + q^T x) + c`` at ``x`` ``(n, 3)``."""
    return 0.5 * jnp.sum(x * hessian_matvec(data.band, x)) + jnp.sum(data.q * x) + data.c


def solve_banded(data: BandedQP) -> QPSolution:
    """Solve the QP: banded Cholesky of the free block, implicit differentiation (module doc).

    ``multipliers`` has one row per control point, ``-(P x + q)``: the Lagrange multipliers of
    the pinned control points, zero (to rounding) on the free ones.
    """
    reduced, rhs = pinned_system(data)
    factor = lax.stop_gradient(factorise(reduced))
    x = lax.custom_linear_solve(
        lambda v: hessian_matvec(reduced, v), rhs, solve=lambda _, r: factor_solve(factor, r), symmetric=True
    )
    multipliers = -(hessian_matvec(data.band, x) + data.q)
    return solved(x, value_at(data, x), multipliers)


def boundary_rows(tables: SplineTables) -> Array:
    """``(6,)`` int32 indices of the pinned boundary control points ``0, 1, 2, m, m + 1, m + 2`` (``m`` may be traced)."""
    first = jnp.arange(DEGREE, dtype=tables.spans.dtype)
    return jnp.concatenate([first, tables.spans + first])


def waypoint_basis(problem: MinJerkProblem, tables: SplineTables) -> tuple[Array, Array, Array]:
    """Span index ``(N,)``, the four non-zero basis values ``(N, 4)`` at the waypoint times, and ``alpha``."""
    t = problem.times
    index, r, alpha = locate(t, tables.spans.astype(t.dtype), t[-1])
    powers = jnp.stack([jnp.ones_like(r), r, r * r, r * r * r], axis=-1)  # (N, 4)
    return index, jnp.einsum("kap,kp->ka", tables.coefficients[index], powers), alpha


def objective_at(problem: MinJerkProblem, tables: SplineTables, x: Array, tracking: Tracking | None = None) -> Array:
    """``()`` ``J = w_g integral |S'''|^2 dt + sum_k w_k |S(t_k) - d_k|^2`` at control points ``x`` ``(n, 3)``;
    with ``tracking``, ``J + w P`` (:mod:`jaxcalli.qp.tip`).

    Evaluated as a sum of squares, without the cancellation of ``1/2 x^T P x + q^T x + c`` against
    its constant: accurate to rounding relative to ``J`` itself, which line searches need near an
    optimum. Differentiable in ``problem`` (the times included) and ``x``.
    """
    index, values, alpha = waypoint_basis(problem, tables)
    window = x[index[:, None] + jnp.arange(BAND + 1, dtype=index.dtype)[None, :]]  # (N, 4, 3)
    residual = jnp.einsum("ka,kad->kd", values, window) - problem.waypoints
    fit = jnp.sum(problem.weights[:, None] * residual * residual)
    value = problem.w_g * jerk_integral(tables.coefficients, x, alpha) + fit
    if tracking is None:
        return value
    return value + tracking.weight * tip_error(x, problem.times, tables, tracking.segments)


def banded_qp(problem: MinJerkProblem, tables: SplineTables, tracking: Tracking | None = None) -> BandedQP:
    """The minimum-jerk QP of :func:`~jaxcalli.objective.qp_data` in band form; with ``tracking``,
    of ``J + w P`` (:mod:`jaxcalli.qp.tip`: per-axis bands, the term's band on x and y).

    Args:
        problem: waypoints ``(N, 3)``, times ``(N,)`` (the end time ``times[-1]`` is the spline's
            duration), weights ``(N,)``, ``w_g``. Padded waypoints go at the end, as copies of
            the last real waypoint at the end time with weight 0.
        tables: :func:`spline_tables` of the real span count, padded to ``m_b``.
        tracking: optional :class:`~jaxcalli.qp.tip.Tracking` (pen-down segment mask ``(N - 1,)``,
            weight ``w``).

    Returns:
        :class:`BandedQP` with ``n = m_b + 3`` control points; the first three are pinned to the
        first waypoint, control points ``m .. m + 2`` to the last, the rest past ``m + 3`` to 0.
    """
    d, w = problem.waypoints, problem.weights
    n = tables.coefficients.shape[0] + DEGREE
    index, values, alpha = waypoint_basis(problem, tables)  # values[k, a] = F_{j+a}(t_k)
    wv = w[:, None] * values
    hwh = outer_band(index, wv, values, n)  # H^T W H
    band = 2.0 * (problem.w_g * alpha**5 * tables.gram + hwh)
    if tracking is not None:  # grouped: x and y with the term, z without
        band = jnp.stack([band + tracking_band(problem.times, tables, tracking, n), band])
    q_rows = index[:, None] + jnp.arange(BAND + 1, dtype=index.dtype)[None, :]  # (N, 4)
    q = jnp.zeros((n, d.shape[1]), wv.dtype).at[q_rows].add(-2.0 * wv[:, :, None] * d[:, None, :])
    c = jnp.sum(w[:, None] * d * d)
    i = jnp.arange(n, dtype=tables.spans.dtype)
    n_real = tables.spans + DEGREE
    start = i < DEGREE
    end = (i >= n_real - DEGREE) & (i < n_real)
    pinned = start | end | (i >= n_real)
    x_pinned = jnp.where(start[:, None], d[0][None, :], 0.0) + jnp.where(end[:, None], d[-1][None, :], 0.0)
    return BandedQP(band=band, q=q, c=c, pinned=pinned, x_pinned=x_pinned)
