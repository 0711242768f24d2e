"""SVG: every shape in document order, each sub-path a stroke, curves sampled to a chord error."""

from __future__ import annotations

import io
import math
import os

import numpy as np

from ..errors import InputError, SourceError
from ..strokes import MAX_POINTS, MAX_STROKES, Character, Frame, Stroke, make_character
from .reader import MAX_SVG_BYTES, open_source, reraise

__all__ = ["load_svg"]


def _segment_count(seg, tol: float) -> int:
    """Pieces for ``seg`` so that uniform sampling in its parameter has chord error <= ``tol``.

    The chord error of a C2 curve sampled at parameter step h is at most ``h**2 / 8 * max|P''|``.
    Cubic: ``|P''| <= 6 max(|P0 - 2P1 + P2|, |P1 - 2P2 + P3|)``; quadratic: ``2 |P0 - 2P1 + P2|``;
    elliptical arc (parameter linear in the eccentric angle): ``max(rx, ry) * sweep**2``.
    """
    import svgelements as se

    def c(p):
        return complex(p[0], p[1])

    if isinstance(seg, se.CubicBezier):
        p0, p1, p2, p3 = c(seg.start), c(seg.control1), c(seg.control2), c(seg.end)
        m = 6.0 * max(abs(p0 - 2 * p1 + p2), abs(p1 - 2 * p2 + p3))
    elif isinstance(seg, se.QuadraticBezier):
        p0, p1, p2 = c(seg.start), c(seg.control), c(seg.end)
        m = 2.0 * abs(p0 - 2 * p1 + p2)
    elif isinstance(seg, se.Arc):
        m = max(float(seg.rx), float(seg.ry)) * float(seg.sweep) ** 2
    else:
        return 1
    if not math.isfinite(m):
        raise SourceError("non-finite curve control point")
    return max(1, math.ceil(math.sqrt(m / (8.0 * tol)))) if m > 0 else 1


def _svg_strokes(shapes, tol: float, label: str) -> list[np.ndarray]:
    import svgelements as se

    strokes: list[list[np.ndarray]] = []
    current: list[np.ndarray] | None = None
    budget = MAX_POINTS
    for shape in shapes:
        path = shape if isinstance(shape, se.Path) else se.Path(shape)
        current = None
        for seg in path:
            if isinstance(seg, se.Move):
                current = [np.array([[seg.end[0], seg.end[1]]], dtype=np.float64)]
                strokes.append(current)
                continue
            if seg.start is None or seg.end is None:
                continue
            if current is None:  # a path that does not start with M (svgelements allows it)
                current = [np.array([[seg.start[0], seg.start[1]]], dtype=np.float64)]
                strokes.append(current)
            n = _segment_count(seg, tol)
            budget -= n
            if budget < 0 or len(strokes) > MAX_STROKES:
                raise SourceError(
                    f"{label}: sampling the curves at {tol:.3g} units gives more than {MAX_POINTS} points "
                    f"or {MAX_STROKES} strokes; simplify the drawing"
                )
            if n == 1:
                pts = np.array([[seg.end[0], seg.end[1]]], dtype=np.float64)
            else:
                pts = np.asarray(seg.npoint(np.linspace(0.0, 1.0, n + 1)[1:]), dtype=np.float64).reshape(-1, 2)
                pts[-1] = (seg.end[0], seg.end[1])
            current.append(pts)
    return [np.concatenate(s, axis=0) for s in strokes]


@reraise
def load_svg(
    source: bytes | str | os.PathLike,
    *,
    name: str = "",
    label: str = "",
    box: float = 1.0,
    chord_error: float = 0.5e-3,
) -> Character:
    """Strokes of an SVG document (bytes or a file path), sampled densely; see :mod:`jaxcalli.sources`."""
    import svgelements as se

    source, name, label = open_source(source, name, label, "SVG", MAX_SVG_BYTES)
    if not (box > 0 and chord_error > 0):
        raise InputError(f"box ({box}) and chord_error ({chord_error}) must be positive")
    try:
        svg = se.SVG.parse(io.BytesIO(source), reify=True, on_error="raise")
    except Exception as e:  # svgelements raises ParseError, ValueError, KeyError ... on bad input
        raise SourceError(f"{label}: not a readable SVG ({type(e).__name__}: {str(e)[:200]})") from None
    if not isinstance(svg, se.SVG):
        raise SourceError(f"{label}: no <svg> element")
    shapes = [e for e in svg.elements() if isinstance(e, se.Shape)]
    if not shapes:
        raise SourceError(f"{label}: no <path> or other shape found")
    frame = None
    w, h = svg.width, svg.height
    if isinstance(w, (int, float)) and isinstance(h, (int, float)) and w > 0 and h > 0 and (svg.viewbox is not None or svg.values.get("width")):
        frame = Frame(float(w), float(h), y_down=True)
    boxes = [b for b in (s.bbox() for s in shapes) if b is not None]
    if not boxes:
        raise SourceError(f"{label}: the shapes have no extent")
    b = np.array(boxes, dtype=np.float64)
    if not np.isfinite(b).all():
        raise SourceError(f"{label}: shape coordinates are not finite")
    extent = max(b[:, 2].max() - b[:, 0].min(), b[:, 3].max() - b[:, 1].min())
    if frame is not None:
        extent = min(extent, max(frame.width, frame.height)) if extent > 0 else max(frame.width, frame.height)
    if not extent > 0:
        extent = 1.0
    # Board scale is at most box / extent (layout fits the frame or the strokes' box inside `box`).
    tol = chord_error * extent / box
    strokes = _svg_strokes(shapes, tol, label)
    return make_character(name, [Stroke(s) for s in strokes], frame, source=label)
