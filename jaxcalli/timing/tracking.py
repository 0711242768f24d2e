"""A predicted-tracking-error term for the re-timing cost: how far the flown tip will be off the plan.

The UAV tilts by ``|a_xy| / g`` to accelerate along the board, and the bristle tip hangs
``L = 0.3 m`` below it, so every m/s^2 of the plan's pen-down acceleration moves the ink by about
``L / g`` (31 mm): the closed loop with its acceleration feedforward tracks the UAV reference, the
tip swings with the tilt (``jaxcalli.sim``, measured: the tip error in contact is the largest part
of the flown ink's error). The term is that predicted tip offset, squared and integrated over the
pen-down segments,

    P(T) = (L / g)^2  sum_{pen-down segments i}  integral_{t_i}^{t_i + T_i} |a_xy(t)|^2 dt,

with ``a`` the acceleration of the QP's solution at durations ``T``; the integral is a midpoint rule
with ``samples`` points per segment. ``P`` is in m^2 s, like ``f``'s fit term per second, and is
differentiable in ``T`` (through the times and through the solve), so ``f(T) + w P(T)`` is still a
cost with an AD gradient in the durations (:func:`tracking_cost`).

The re-timing driver minimises ``f + w P`` when ``TimingOptions.tracking_weight`` ``w`` is > 0
(:class:`~jaxcalli.timing.cost.SegmentCost` with a ``segments`` mask: :func:`tip_error_tables`, the
same integral on the possibly padded spline tables of a batch); ``experiments/retiming_tracking.py``
minimises it offline with SciPy, ``experiments/retiming_tracking_hook.py`` through the library.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
from jax import Array

from ..spline import basis_matrix, locate

if TYPE_CHECKING:
    from ..qp.banded import SplineTables
    from .cost import SegmentCost

__all__ = ["TIP_SWING", "pen_down_segments", "predicted_tip_error", "tip_error_tables", "tracking_cost"]

TIP_SWING = 0.30 / 9.81  # s^2, brush length over g: tip offset (m) per m/s^2 of the plan's acceleration


def pen_down_segments(pen_down) -> Array:
    """``(N - 1,)`` float mask of the segments between two pen-down waypoints."""
    d = jnp.asarray(pen_down, dtype=bool)
    return (d[:-1] & d[1:]).astype(jnp.float64)


def predicted_tip_error(x: Array, times: Array, spans: int, segments: Array, samples: int = 4, swing: float = TIP_SWING) -> Array:
    """``P`` (m^2 s) for control points ``x`` ``(m + 3, 3)``, waypoint times ``(N,)`` and the
    pen-down ``segments`` mask ``(N - 1,)``."""
    T = jnp.diff(times)
    s = (jnp.arange(samples, dtype=times.dtype) + 0.5) / samples
    t = (times[:-1, None] + s[None, :] * T[:, None]).ravel()
    a = basis_matrix(t, spans, times[-1], order=2) @ x  # (N-1)*samples, 3
    per = jnp.sum(a[:, :2] ** 2, axis=1).reshape(T.shape[0], samples).mean(axis=1) * T
    return swing**2 * jnp.sum(segments * per)


def _sample_times(times: Array, samples: int) -> tuple[Array, Array]:
    """Midpoint-rule times ``((N - 1) samples,)`` and the durations ``(N - 1,)``."""
    T = jnp.diff(times)
    s = (jnp.arange(samples, dtype=times.dtype) + 0.5) / samples
    return (times[:-1, None] + s[None, :] * T[:, None]).ravel(), T


def tip_error_tables(x: Array, times: Array, tables: SplineTables, segments: Array, samples: int = 4) -> Array:
    """``P`` (m^2 s) as :func:`predicted_tip_error`, on spline ``tables``
    (:func:`~jaxcalli.qp.banded.spline_tables`, possibly padded: the span count may be traced).

    ``x`` ``(m_b + 3, 3)`` control points, ``times`` ``(N_b,)``, ``segments`` ``(N_b - 1,)`` (0 on
    padded segments, whose duration is 0 anyway)."""
    t, T = _sample_times(times, samples)
    total = times[-1]
    spans = tables.spans.astype(times.dtype)

    def basis(t_):
        index, r, _ = locate(t_, spans, total)
        powers = jnp.stack([jnp.ones_like(r), r, r * r, r * r * r], axis=-1)
        return jnp.einsum("kap,kp->ka", tables.coefficients[index], powers)

    ones = jnp.ones_like(t)  # row k depends on t_k alone: one tangent gives every second derivative
    d2b = jax.jvp(lambda t_: jax.jvp(basis, (t_,), (ones,))[1], (t,), (ones,))[1]  # (K, 4), 1/s^2
    rows = locate(t, spans, total)[0][:, None] + jnp.arange(4, dtype=jnp.int32)[None, :]
    a = jnp.einsum("ka,kad->kd", d2b, x[rows])  # (K, 3) m/s^2
    per = jnp.sum(a[:, :2] ** 2, axis=1).reshape(T.shape[0], samples).mean(axis=1) * T
    return TIP_SWING**2 * jnp.sum(segments * per)


def tracking_cost(be: SegmentCost, T: Array, segments: Array, weight: float, spans: int, samples: int = 4) -> Array:
    """``f(T) + weight * P(T)`` for the unpadded ``spans``-span problem of ``be``: the re-timing cost
    with the predicted tip error (NaN where the solve failed)."""
    from .cost import with_durations

    f, sol = be.cost_and_solution(T)
    times = with_durations(be.problem, T).times
    return f + weight * predicted_tip_error(sol.x, times, spans, segments, samples)
