"""The re-timing with the predicted-tracking-error term: pen-down segment masks and when the term is on.

The term itself, ``w P`` with ``P`` the predicted tip swing of the tilt integrated over the pen-down
segments, is part of the minimum-jerk QP (:mod:`jaxcalli.qp.tip`): with
``TimingOptions.tracking_weight`` ``w`` > 0 the re-timing minimises

    f_w(T) = min_x  w_g jerk(x, T) + fit(x, T) + w P(x, T),

the optimal value of that QP, and the plan flies its solution ``x*(T)``: the trajectory too trades
jerk for trackability. ``f_w`` is an optimal value like ``f``, so its gradient is the envelope
formula (the Lagrangian at the fixed solution, :meth:`~jaxcalli.timing.cost.SegmentCost.lagrangian`)
and the re-timing converges as it does without the term. The driver passes the term's
:class:`~jaxcalli.timing.cost.SegmentCost` a ``segments`` mask (:func:`pen_down_segments`, padded
for a batch by :func:`padded_segments`); with weight 0, or no pen-down segment, it passes none
(:func:`is_tracked`) and the program is the minimum-jerk one, bit for bit.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..errors import InputError
from ..qp.tip import TIP_SWING, tip_error

__all__ = ["TIP_SWING", "check_pen_down", "is_tracked", "padded_segments", "pen_down_flags", "pen_down_segments", "tip_error"]


def pen_down_segments(pen_down) -> Array:
    """``(N - 1,)`` float mask of the segments between two pen-down waypoints."""
    d = jnp.asarray(pen_down, dtype=bool)
    return (d[:-1] & d[1:]).astype(jnp.float64)


def is_tracked(segments: Any, options: Any) -> bool:
    """Whether the re-timing carries the tracking term (host arrays): ``segments`` given, with a
    pen-down segment, and ``options.tracking_weight`` > 0."""
    if segments is None or not float(np.asarray(options.tracking_weight)) > 0:
        return False
    return bool(np.any(np.asarray(segments) > 0))


def check_pen_down(pen_down: Any, n: int, name: str = "pen_down") -> np.ndarray:
    """``pen_down`` as ``(n,)`` booleans, or an :class:`InputError` naming ``name`` and what it must be."""
    flags = np.asarray(pen_down)
    if flags.shape != (n,) or not (flags.dtype == bool or np.issubdtype(flags.dtype, np.integer)):
        raise InputError(f"{name} must be {n} booleans (one per waypoint), got shape {flags.shape} of {flags.dtype}")
    return flags.astype(bool)


def pen_down_flags(pen_down: Any, sizes: list[int]) -> list[np.ndarray]:
    """Per problem of ``sizes`` waypoints its ``(N,)`` pen-down flags (all False when ``pen_down`` is
    None: no segment counts, the tracking term is off), checked."""
    if pen_down is None:
        return [np.zeros(n, bool) for n in sizes]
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
