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

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from ..errors import InputError
from ..spline import basis_matrix, locate

__all__ = [
    "TIP_SWING",
    "check_pen_down",
    "padded_segments",
    "pen_down_flags",
    "pen_down_segments",
    "predicted_tip_error",
    "tip_error_tables",
    "tracking_cost",
]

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


def tip_error_tables(x: Array, times: Array, tables: Any, segments: Array, samples: int = 4) -> Array:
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


def tracking_cost(be: Any, T: Array, segments: Array, weight: float, spans: int, samples: int = 4) -> Array:
    """``f(T) + weight * P(T)`` for the unpadded ``spans``-span problem of ``be`` (a
    :class:`~jaxcalli.timing.cost.SegmentCost` without ``segments``): the re-timing cost with the
    predicted tip error (NaN where the solve failed)."""
    f, sol = be.cost_and_solution(T)
    times = be.timed(T).times
    return f + weight * predicted_tip_error(sol.x, times, spans, segments, samples)


def check_pen_down(pen_down: Any, n: int, name: str = "pen_down") -> np.ndarray:
    """``pen_down`` as ``(n,)`` booleans, or an :class:`InputError` naming ``name`` and what it must be."""
    flags = np.asarray(pen_down)
    if flags.shape != (n,) or not (flags.dtype == bool or np.issubdtype(flags.dtype, np.integer)):
        raise InputError(f"{name} must be {n} booleans (one per waypoint), got shape {flags.shape} of {flags.dtype}")
    return flags.astype(bool)


def pen_down_flags(pen_down: Any, sizes: list[int]) -> list[np.ndarray]:
    """Per problem of ``sizes`` waypoints its ``(N,)`` pen-down flags (all True when ``pen_down`` is
    None: every segment counts), checked."""
    if pen_down is None:
        return [np.ones(n, bool) for n in sizes]
    pen_down = list(pen_down)
    if len(pen_down) != len(sizes):
        raise InputError(f"pen_down has {len(pen_down)} entries for {len(sizes)} problems")
    return [check_pen_down(f, n, f"pen_down[{i}]") for i, (f, n) in enumerate(zip(pen_down, sizes))]


def padded_segments(pen_down: list, n_pad: int, extra: int) -> np.ndarray:
    """``(B, n_pad - 1)`` pen-down segment masks of a padded batch (host): each problem's flags
    ``(N_i,)`` padded with pen-up waypoints to ``n_pad``, and ``extra`` copies of the first for the
    padded batch entries."""
    flags = [np.asarray(f, bool) for f in pen_down]
    flags = flags + [flags[0]] * extra
    down = [np.concatenate([f, np.zeros(n_pad - f.shape[0], bool)]) for f in flags]
    return np.stack([(d[:-1] & d[1:]).astype(np.float64) for d in down])
