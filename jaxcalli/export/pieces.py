"""Piecewise polynomials in local time: the common currency of the exports.

A :class:`Pieces` holds ``P`` polynomial pieces of one 3-D curve, each in ascending powers of
the time since the piece's start (the convention of the Crazyflie firmware and of Crazyswarm2's
``uav_trajectory.py``). A clamped cubic B-spline with ``m`` spans is exactly ``m`` cubic pieces
(:func:`spline_pieces`, via ``scipy.interpolate.PPoly.from_spline``, which the clamped end knots
give zero-length intervals that are dropped here).

Everything is numpy/scipy; times in seconds, positions in metres.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["Pieces", "contact_intervals", "evaluate_pieces", "from_bspline", "spline_pieces", "window"]


class Pieces(NamedTuple):
    """``P`` polynomial pieces of a 3-D curve.

    Attributes:
        durations: ``(P,)`` piece durations in seconds, all > 0.
        coefficients: ``(P, 3, D + 1)``: ``coefficients[i, axis, k]`` multiplies ``tau**k``, where
            ``tau`` is the time since piece ``i`` started (m / s**k).
    """

    durations: np.ndarray
    coefficients: np.ndarray

    @property
    def count(self) -> int:  # type: ignore[override]  # shadows tuple.count (public name, kept)
        """Number of pieces ``P``."""
        return int(self.durations.shape[0])

    @property
    def degree(self) -> int:
        """Polynomial degree ``D``."""
        return int(self.coefficients.shape[-1]) - 1

    @property
    def starts(self) -> np.ndarray:
        """``(P + 1,)`` break times: 0, the piece ends, the total duration."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    @property
    def duration(self) -> float:
        """Total duration in seconds (the last break time, so that both agree to the bit)."""
        return float(np.cumsum(self.durations)[-1])


def from_bspline(knots: np.ndarray, control_points: np.ndarray, degree: int) -> Pieces:
    """The pieces of ``BSpline(knots, control_points, degree)``, zero-length intervals dropped.

    ``control_points`` is ``(n, 3)``; the result has ``degree + 1`` coefficients per axis.
    """
    from scipy.interpolate import BSpline, PPoly

    knots = np.asarray(knots, dtype=np.float64)
    control_points = np.asarray(control_points, dtype=np.float64)
    per_axis = [PPoly.from_spline(BSpline(knots, control_points[:, a], degree)) for a in range(3)]
    x = per_axis[0].x
    keep = np.diff(x) > 0
    # PPoly stores descending powers of (t - x[i]): reverse to ascending
    coefficients = np.stack([pp.c[::-1, :][:, keep].T for pp in per_axis], axis=1)
    return Pieces(durations=np.diff(x)[keep], coefficients=np.ascontiguousarray(coefficients))


def spline_pieces(trajectory) -> Pieces:
    """The exact cubic pieces of a :class:`~jaxcalli.trajectory.Trajectory` (board frame), one per span."""
    return from_bspline(trajectory.knots, trajectory.control_points, 3)


def _locate(pieces: Pieces, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piece index and local time for each ``t``; a break belongs to the piece it ends (as Crazyswarm2 reads)."""
    starts = pieces.starts
    index = np.clip(np.searchsorted(starts, t, side="left") - 1, 0, pieces.count - 1)
    return index, t - starts[index]


def derivative_coefficients(coefficients: np.ndarray, order: int) -> np.ndarray:
    """Ascending coefficients ``(..., D + 1)`` of the ``order``-th derivative (same length, zero padded)."""
    out = np.array(coefficients, dtype=np.float64, copy=True)
    size = out.shape[-1]
    for _ in range(order):
        out = np.concatenate([out[..., 1:] * np.arange(1, size), np.zeros(out.shape[:-1] + (1,))], axis=-1)
    return out


def evaluate_pieces(pieces: Pieces, t, order: int = 0) -> np.ndarray:
    """Position (``order=0``) or its ``order``-th time derivative at times ``t`` ``(K,)``: ``(K, 3)``.

    Horner's rule on the ascending coefficients in the piece's local time.
    """
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    index, tau = _locate(pieces, t)
    c = derivative_coefficients(pieces.coefficients, order)[index]  # (K, 3, D + 1)
    out = np.zeros((t.shape[0], 3))
    for k in range(c.shape[-1] - 1, -1, -1):
        out = out * tau[:, None] + c[:, :, k]
    return out


def _shift(coefficients: np.ndarray, s: float) -> np.ndarray:
    """Ascending coefficients ``(3, D + 1)`` of ``p(tau + s)`` (a Taylor shift)."""
    size = coefficients.shape[-1]
    out = np.zeros_like(coefficients)
    for j in range(size):
        # p^(j)(s) / j!
        c = derivative_coefficients(coefficients, j)
        value = np.zeros(coefficients.shape[0])
        for k in range(size - 1, -1, -1):
            value = value * s + c[:, k]
        out[:, j] = value / math.factorial(j)
    return out


def window(pieces: Pieces, t0: float, t1: float) -> Pieces:
    """The pieces restricted to ``[t0, t1]``, re-based so that local time 0 is ``t0`` (exact up to rounding)."""
    starts = pieces.starts
    first = int(np.clip(np.searchsorted(starts, t0, side="right") - 1, 0, pieces.count - 1))
    last = int(np.clip(np.searchsorted(starts, t1, side="left") - 1, 0, pieces.count - 1))
    durations, coefficients = [], []
    for i in range(first, last + 1):
        a, b = max(starts[i], t0), min(starts[i + 1], t1)
        if b - a <= 0:
            continue
        c = pieces.coefficients[i]
        durations.append(b - a)
        coefficients.append(_shift(c, a - starts[i]) if a > starts[i] else c)
    return Pieces(np.asarray(durations), np.asarray(coefficients))


def contact_intervals(pieces: Pieces, board_z: float) -> tuple[tuple[float, float], ...]:
    """Intervals ``(t_down, t_up)`` where the curve's ``z <= board_z``, from the exact roots of each piece.

    Roots of ``z - board_z`` come from ``scipy.interpolate.PPoly.solve``; each gap between
    consecutive roots is classified by the sign at its midpoint, so touching without crossing
    does not split an interval.
    """
    from scipy.interpolate import PPoly

    starts = pieces.starts
    pp = PPoly(pieces.coefficients[:, 2, ::-1].T.copy(), starts, extrapolate=False)
    roots = pp.solve(board_z, discontinuity=False, extrapolate=False)
    # a root on a break can fall just outside both pieces in floating point: add those breaks
    on_break = starts[np.abs(evaluate_pieces(pieces, starts)[:, 2] - board_z) <= 1e-12]
    roots = np.unique(np.clip(np.concatenate([roots[np.isfinite(roots)], on_break]), starts[0], starts[-1]))
    cuts = np.concatenate([[starts[0]], roots, [starts[-1]]])
    cuts = cuts[np.concatenate([[True], np.diff(cuts) > 1e-9])]
    if cuts[-1] < starts[-1]:
        cuts[-1] = starts[-1]
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    down = evaluate_pieces(pieces, mids)[:, 2] <= board_z
    intervals: list[list[float]] = []
    for i, is_down in enumerate(down):
        if not is_down:
            continue
        if intervals and intervals[-1][1] == cuts[i]:
            intervals[-1][1] = float(cuts[i + 1])
        else:
            intervals.append([float(cuts[i]), float(cuts[i + 1])])
    return tuple((a, b) for a, b in intervals)
