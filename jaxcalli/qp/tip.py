"""The predicted-tracking-error term of the minimum-jerk QP: the brush tip's swing, on the x and y axes.

The UAV tilts by ``|a_xy| / g`` to accelerate along the board, and the bristle tip hangs
``L = 0.3 m`` below it, so every m/s^2 of the plan's pen-down acceleration moves the ink by about
``L / g`` (31 mm; ``jaxcalli.sim``, measured: the tip error in contact is the largest part of the
flown ink's error). The term is that predicted tip offset, squared and integrated over the
pen-down segments,

    P(x, t) = (L / g)^2  sum_{pen-down segments i}  integral_{t_i}^{t_{i+1}} |a_xy(t)|^2 dt,

a midpoint rule with :data:`SAMPLES` points per segment. Each sample ``t_k`` of segment ``i``
contributes ``omega_k |b''(t_k)^T x_xy|^2`` with ``omega_k = (L / g)^2 T_i / SAMPLES`` and the four
non-zero second derivatives ``b''(t_k)`` of the basis, so ``P`` is quadratic in the control points
with a band of half-bandwidth 3, like the fit term. The QP of :mod:`jaxcalli.qp.banded` then
minimises ``J(x) + w P(x)`` (``w`` in 1/s, :class:`Tracking`): its Hessian gets
``2 w sum_k omega_k b''_k b''_k^T`` on x and y only (:func:`tracking_band`), so the axes have
their own bands (``(3, n, 4)``); z, the press into the board, does not tilt the vehicle and keeps
the minimum-jerk Hessian. ``P`` is in m^2 s; everything here takes possibly padded spline tables
(padded segments have duration 0 and mask 0, so they add exactly zero).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from ..spline import locate

__all__ = ["SAMPLES", "TIP_SWING", "TRACKED_AXES", "Tracking", "sample_basis", "tip_error", "tracking_band"]

TIP_SWING = 0.30 / 9.81  # s^2, brush length over g: tip offset (m) per m/s^2 of the plan's acceleration

SAMPLES = 4
"""Midpoint-rule points per segment."""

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


def sample_basis(times: Array, tables: Any, samples: int = SAMPLES) -> tuple[Array, Array, Array]:
    """``(first, d2b, dt)`` at the midpoint-rule times of every segment: the first control point
    ``(K,)`` of each sample's four, the basis' second derivatives there ``(K, 4)`` (1/s^2) and the
    rule's weight ``T_i / samples`` ``(K,)`` (s), ``K = (N - 1) samples``; ``times`` ``(N,)``,
    ``tables`` :class:`~jaxcalli.qp.banded.SplineTables` (possibly padded)."""
    T = jnp.diff(times)
    s = (jnp.arange(samples, dtype=times.dtype) + 0.5) / samples
    t = (times[:-1, None] + s[None, :] * T[:, None]).ravel()
    total = times[-1]
    spans = tables.spans.astype(times.dtype)

    def basis(t_):
        index, r, _ = locate(t_, spans, total)
        powers = jnp.stack([jnp.ones_like(r), r, r * r, r * r * r], axis=-1)
        return jnp.einsum("kap,kp->ka", tables.coefficients[index], powers)

    ones = jnp.ones_like(t)  # row k depends on t_k alone: one tangent gives every second derivative
    d2b = jax.jvp(lambda t_: jax.jvp(basis, (t_,), (ones,))[1], (t,), (ones,))[1]
    return locate(t, spans, total)[0], d2b, jnp.repeat(T / samples, samples)


def tip_error(x: Array, times: Array, tables: Any, segments: Array, samples: int = SAMPLES) -> Array:
    """``()`` ``P`` (m^2 s) of control points ``x`` ``(n, 3)`` at waypoint ``times`` ``(N,)`` over
    the pen-down ``segments`` ``(N - 1,)`` (see the module doc). Differentiable in ``x`` and ``times``."""
    first, d2b, dt = sample_basis(times, tables, samples)
    rows = first[:, None] + jnp.arange(4, dtype=first.dtype)[None, :]
    a = jnp.einsum("ka,kad->kd", d2b, x[rows])  # (K, 3) m/s^2
    mask = jnp.repeat(segments, samples)
    return TIP_SWING**2 * jnp.sum(mask * dt * jnp.sum(a[:, :TRACKED_AXES] ** 2, axis=1))


def tracking_band(times: Array, tables: Any, tracking: Tracking, n: int, samples: int = SAMPLES) -> Array:
    """``(n, 4)`` lower band of the Hessian of ``w P`` on one tracked axis,
    ``2 w (L / g)^2 sum_k mask_k dt_k b''_k b''_k^T`` (band storage of :mod:`jaxcalli.qp.banded`)."""
    from .banded import outer_band

    first, d2b, dt = sample_basis(times, tables, samples)
    omega = 2.0 * tracking.weight * TIP_SWING**2 * jnp.repeat(tracking.segments, samples) * dt
    return outer_band(first, omega[:, None] * d2b, d2b, n)
