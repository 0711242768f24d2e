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

The re-timing driver (:mod:`jaxcalli.timing.driver`, :mod:`jaxcalli.timing.cost`) does not call it
yet: ``experiments/retiming_tracking.py`` minimises ``f + w P`` with its own projected optimiser
and flies the result.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from ..spline import basis_matrix
from .cost import SegmentCost, with_durations

__all__ = ["TIP_SWING", "pen_down_segments", "predicted_tip_error", "tracking_cost"]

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


def tracking_cost(be: SegmentCost, T: Array, segments: Array, weight: float, spans: int, samples: int = 4) -> Array:
    """``f(T) + weight * P(T)`` for the unpadded ``spans``-span problem of ``be``: the re-timing cost
    with the predicted tip error (NaN where the solve failed)."""
    f, sol = be.cost_and_solution(T)
    times = with_durations(be.problem, T).times
    return f + weight * predicted_tip_error(sol.x, times, spans, segments, samples)
