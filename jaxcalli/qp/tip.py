"""The predicted-tracking-error term of the minimum-jerk QP: the brush tip's swing, on the x and y axes.

The UAV tilts by ``|a_xy| / g`` to accelerate along the board, and the bristle tip hangs
``L = 0.3 m`` below it, so every m/s^2 of the plan's pen-down acceleration moves the ink by about
``L / g`` (31 mm; ``jaxcalli.sim``, measured: the tip error in contact is the largest part of the
flown ink's error). The term is that predicted tip offset, squared and integrated over the
pen-down segments,

    P(x, t) = (L / g)^2  sum_{pen-down segments i}  integral_{t_i}^{t_{i+1}} |a_xy(t)|^2 dt.

The integral is exact. A cubic spline's acceleration is linear on each span, ``a = a0 + r D``
(``r`` in [0, 1]), so the integral from the span's start to ``r`` is
``(r |a0|^2 + r^2 a0.D + r^3 |D|^2 / 3) / alpha`` (``alpha = m / T``), and with
``F(t) = integral_0^t |a|^2`` the term is ``sum_i seg_i (F(t_{i+1}) - F(t_i))``: whole spans
counted ``c_j`` times and the partial spans at the waypoints. ``F`` is continuously differentiable
in the waypoint times (``dF/dt = |a(t)|^2``), so ``P``, unlike a fixed-node quadrature (whose nodes
cross the knots, where ``|a|^2`` has kinks), is as smooth in the durations as the fit term.

``P`` is quadratic in the control points, a sum of ``4 x 4`` blocks on each span's four control
points: a band of half-bandwidth 3, like the fit term. The QP of :mod:`jaxcalli.qp.banded` then
minimises ``J(x) + w P(x)`` (``w`` in 1/s, :class:`Tracking`): its Hessian gets ``2 w`` times
``P``'s blocks on x and y only (:func:`tracking_band`), so the axes have their own bands
(``(3, n, 4)``); z, the press into the board, does not tilt the vehicle and keeps the minimum-jerk
Hessian. ``P`` is in m^2 s; everything here takes possibly padded spline tables (padded spans have
zero coefficients and padded segments mask 0, so they add exactly zero).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from ..spline import locate
from .band_sums import LOWER_COLS, LOWER_ROWS, span_band

__all__ = ["TIP_SWING", "TRACKED_AXES", "Tracking", "segment_ends", "tip_error", "tracking_band"]

TIP_SWING = 0.30 / 9.81  # s^2, brush length over g: tip offset (m) per m/s^2 of the plan's acceleration

TRACKED_AXES = 2
"""The term is on the first two axes (x, y: along the board)."""


class Tracking(NamedTuple):
    """The tracking term of one problem (a pytree; fields may carry a batch axis).

    Attributes:
        segments: ``(N - 1,)`` float mask of the pen-down segments (0 on padded segments).
        weight: ``()`` ``w`` in 1/s (traced: a new weight does not compile again).
    """

    segments: Array
    weight: Array


class _Pieces(NamedTuple):
    """The integral's pieces: ``A0``, ``D`` ``(m_b, 4)`` the basis' acceleration at each span's start
    and its change over the span (1/s^2); ``counts`` ``(m_b,)`` how often each whole span is counted;
    ``span`` ``(N,)``, ``r`` ``(N,)`` and ``ends`` ``(N,)`` each waypoint's span, local parameter and
    the weight of ``F(t_k)``; ``alpha`` ``m / T``."""

    A0: Array
    D: Array
    counts: Array
    span: Array
    r: Array
    ends: Array
    alpha: Array


def _pieces(times: Array, tables: Any, segments: Array) -> _Pieces:
    index, r, alpha = locate(times, tables.spans.astype(times.dtype), times[-1])
    c = tables.coefficients  # (m_b, 4, 4): basis a of span j is sum_p c[j, a, p] r^p
    A0, D = 2.0 * alpha**2 * c[:, :, 2], 6.0 * alpha**2 * c[:, :, 3]
    ends = segment_ends(segments)
    per_span = jnp.zeros((c.shape[0],), ends.dtype).at[index].add(ends)
    counts = jnp.sum(per_span) - jnp.cumsum(per_span)  # span j whole in F(t_k) for every k with index_k > j
    return _Pieces(A0, D, counts, index, r, ends, alpha)


def segment_ends(segments: Array) -> Array:
    """``(N,)`` the weight ``e_k`` of ``F(t_k)`` in ``P``: +1 where a pen-down segment of ``segments``
    ``(N - 1,)`` ends at waypoint k, -1 where one starts (0 where both or neither)."""
    zero = jnp.zeros((1,), segments.dtype)
    return jnp.concatenate([zero, segments]) - jnp.concatenate([segments, zero])


def _partial(r: Array) -> tuple[Array, Array, Array]:
    """The weights of ``|a0|^2``, ``a0.D`` and ``|D|^2`` in the integral over ``[0, r]`` of a span (times ``alpha``)."""
    return r, r * r, r * r * r / 3.0


def tip_error(x: Array, times: Array, tables: Any, segments: Array) -> Array:
    """``()`` ``P`` (m^2 s) of control points ``x`` ``(n, 3)`` at waypoint ``times`` ``(N,)`` over
    the pen-down ``segments`` ``(N - 1,)`` (see the module doc). Differentiable in ``x`` and ``times``."""
    p = _pieces(times, tables, segments)
    m = p.A0.shape[0]
    windows = x[jnp.arange(m)[:, None] + jnp.arange(4)[None, :], :TRACKED_AXES]  # (m_b, 4, 2)
    a0 = jnp.einsum("ja,jad->jd", p.A0, windows)
    d = jnp.einsum("ja,jad->jd", p.D, windows)
    aa, ad, dd = jnp.sum(a0 * a0, axis=1), jnp.sum(a0 * d, axis=1), jnp.sum(d * d, axis=1)  # (m_b,)
    whole = jnp.sum(p.counts * (aa + ad + dd / 3.0))
    u, v, w = _partial(p.r)
    part = jnp.sum(p.ends * (u * aa[p.span] + v * ad[p.span] + w * dd[p.span]))
    return TIP_SWING**2 * (whole + part) / p.alpha


def tracking_band(times: Array, tables: Any, tracking: Tracking, n: int) -> Array:
    """``(n, 4)`` lower band of the Hessian of ``w P`` on one tracked axis (band storage of
    :mod:`jaxcalli.qp.banded`): ``2 w (L / g)^2 / alpha`` times each span's block
    ``c_aa A0 A0^T + c_ad (A0 D^T + D A0^T) / 2 + c_dd D D^T``, the weights ``c`` of the span's
    whole counts and of the partial spans at the waypoints in it (``c_aa = counts + sum e_k r_k``,
    ``c_ad = counts + sum e_k r_k^2``, ``c_dd = counts / 3 + sum e_k r_k^3 / 3``): one block per span,
    placed by shifts (:func:`~jaxcalli.qp.band_sums.span_band`), no scatter into the band."""
    p = _pieces(times, tables, tracking.segments)
    m = p.A0.shape[0]
    u, v, w = _partial(p.r)
    partial = jax.ops.segment_sum(p.ends[:, None] * jnp.stack([u, v, w], axis=1), p.span, m, indices_are_sorted=True)
    c_aa, c_ad, c_dd = p.counts + partial[:, 0], p.counts + partial[:, 1], p.counts / 3.0 + partial[:, 2]
    a0_a, a0_b, d_a, d_b = p.A0[:, LOWER_ROWS], p.A0[:, LOWER_COLS], p.D[:, LOWER_ROWS], p.D[:, LOWER_COLS]
    blocks = c_aa[:, None] * a0_a * a0_b + c_ad[:, None] * 0.5 * (a0_a * d_b + d_a * a0_b) + c_dd[:, None] * d_a * d_b
    scale = 2.0 * tracking.weight * TIP_SWING**2 / p.alpha
    return scale * span_band(blocks, n)
