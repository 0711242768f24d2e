"""Handwriting data: :class:`Stroke`, :class:`Frame` and :class:`Character`, with validation.

A character is an ordered list of strokes; the order is the writing order and nothing in jaxcalli
reorders it. A stroke is an ordered (chronological) list of 2-D points in the source's own units,
with optional timestamps (seconds), pen pressure (0..1) and ink width (source units, like the
points). Board coordinates (metres) come later, from :mod:`jaxcalli.layout`.

Everything here is plain NumPy: handwriting is input data, not something we differentiate.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import InputError
from .limits import MAX_COORDINATE, MAX_POINTS, MAX_STROKES, MIN_FRAME_SIDE

__all__ = ["Stroke", "Frame", "Character", "MAX_POINTS", "MAX_STROKES", "MAX_COORDINATE", "make_stroke", "make_character"]


class Stroke(NamedTuple):
    """One pen-down stroke.

    Attributes:
        points: ``(K, 2)`` float64, source units, chronological order, ``K >= 1``.
        t: ``(K,)`` float64 seconds, strictly increasing, or ``None``.
        pressure: ``(K,)`` float64 in ``[0, 1]``, or ``None``.
        width: ``(K,)`` float64 >= 0, the ink width at each point in source units (an SVG
            ``stroke-width``, a Make Me a Hanzi outline's width along its median), or ``None``
            when the source does not say.
    """

    points: np.ndarray
    t: np.ndarray | None = None
    pressure: np.ndarray | None = None
    width: np.ndarray | None = None


class Frame(NamedTuple):
    """The writing area of a source, in source units: ``[x0, x0 + width] x [y0, y0 + height]``.

    ``y_down`` is true when the source's y axis points down the page (SVG, tablets, screens).
    """

    width: float
    height: float
    y_down: bool = True
    x0: float = 0.0
    y0: float = 0.0


class Character(NamedTuple):
    """A named, ordered list of strokes and, optionally, the frame they were written in."""

    name: str
    strokes: tuple[Stroke, ...]
    frame: Frame | None = None

    @property
    def n_points(self) -> int:
        return sum(int(s.points.shape[0]) for s in self.strokes)


def _where(source: str, i: int) -> str:
    return f"{source}: stroke {i}" if source else f"stroke {i}"


def _as_float_array(value, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be numbers, in lists of equal lengths") from None
    except OverflowError:
        raise InputError(f"{what} holds a number too large for a coordinate") from None
    return arr


def make_stroke(points, t=None, pressure=None, width=None, *, index: int = 0, source: str = "") -> Stroke:
    """Validate and build a :class:`Stroke`.

    Raises :class:`InputError` naming ``source``, the stroke ``index`` and the first bad point when
    points are not finite or too large, the stroke is empty, timestamps are not strictly increasing,
    pressure is outside ``[0, 1]`` or a width is negative, not finite or too large.
    """
    where = _where(source, index)
    pts = _as_float_array(points, f"{where}: points")
    if pts.ndim != 2 or pts.shape[1] != 2:
        if pts.size == 0:
            raise InputError(f"{where}: the stroke is empty; give at least one [x, y] point")
        raise InputError(f"{where}: points must be a list of [x, y] pairs, got shape {pts.shape}")
    k = pts.shape[0]
    if k == 0:
        raise InputError(f"{where}: the stroke is empty; give at least one [x, y] point")
    if k > MAX_POINTS:
        raise InputError(f"{where}: {k} points is more than the limit of {MAX_POINTS}")
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        j = int(np.argmax(bad))
        raise InputError(f"{where}, point {j}: coordinates {pts[j].tolist()} are not finite")
    big = (np.abs(pts) > MAX_COORDINATE).any(axis=1)
    if big.any():
        j = int(np.argmax(big))
        raise InputError(f"{where}, point {j}: coordinates {pts[j].tolist()} exceed {MAX_COORDINATE:g}")
    tt = None
    if t is not None:
        tt = _as_float_array(t, f"{where}: t")
        if tt.shape != (k,):
            raise InputError(f"{where}: t has shape {tt.shape}, expected ({k},) like the points")
        bad = ~np.isfinite(tt)
        if bad.any():
            j = int(np.argmax(bad))
            raise InputError(f"{where}, point {j}: timestamp {tt[j]} is not finite")
        nonincr = np.diff(tt) <= 0
        if nonincr.any():
            j = int(np.argmax(nonincr)) + 1
            raise InputError(
                f"{where}, point {j}: timestamps must increase strictly (t[{j - 1}] = {tt[j - 1]:g} s, t[{j}] = {tt[j]:g} s)"
            )
    pp = None
    if pressure is not None:
        pp = _as_float_array(pressure, f"{where}: pressure")
        if pp.shape != (k,):
            raise InputError(f"{where}: pressure has shape {pp.shape}, expected ({k},) like the points")
        bad = ~(np.isfinite(pp) & (pp >= 0.0) & (pp <= 1.0))
        if bad.any():
            j = int(np.argmax(bad))
            raise InputError(f"{where}, point {j}: pressure {pp[j]} is not in [0, 1]")
    ww = None
    if width is not None:
        ww = _as_float_array(width, f"{where}: width")
        if ww.shape != (k,):
            raise InputError(f"{where}: width has shape {ww.shape}, expected ({k},) like the points")
        bad = ~(np.isfinite(ww) & (ww >= 0.0) & (ww <= MAX_COORDINATE))
        if bad.any():
            j = int(np.argmax(bad))
            raise InputError(f"{where}, point {j}: width {ww[j]} is not a length in [0, {MAX_COORDINATE:g}]")
    return Stroke(pts, tt, pp, ww)


def make_character(name: str, strokes, frame: Frame | None = None, *, source: str = "") -> Character:
    """Validate and build a :class:`Character` from :class:`Stroke` objects or ``(points, t, pressure, width)`` tuples."""
    label = source or name or "character"
    strokes = list(strokes)
    if not strokes:
        raise InputError(f"{label}: no strokes found")
    if len(strokes) > MAX_STROKES:
        raise InputError(f"{label}: {len(strokes)} strokes is more than the limit of {MAX_STROKES}")
    out = []
    total = 0
    for i, s in enumerate(strokes):
        if not isinstance(s, Stroke):
            s = Stroke(*s) if isinstance(s, tuple) else Stroke(s)
        s = make_stroke(s.points, s.t, s.pressure, s.width, index=i, source=source)
        total += s.points.shape[0]
        if total > MAX_POINTS:
            raise InputError(f"{label}: more than {MAX_POINTS} points in all")
        out.append(s)
    if frame is not None:
        vals = (frame.width, frame.height, frame.x0, frame.y0)
        if not all(np.isfinite(v) for v in vals) or frame.width <= 0 or frame.height <= 0:
            raise InputError(f"{label}: frame must have finite, positive width and height, got {frame}")
        if not (all(abs(v) <= MAX_COORDINATE for v in vals) and MIN_FRAME_SIDE <= max(frame.width, frame.height)):
            raise InputError(
                f"{label}: frame {frame.width:g} x {frame.height:g} at ({frame.x0:g}, {frame.y0:g}) is outside "
                f"[{MIN_FRAME_SIDE:g}, {MAX_COORDINATE:g}] source units"
            )
    return Character(str(name), tuple(out), frame)
