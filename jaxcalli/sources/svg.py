"""SVG read as drawn: every painted outline in document order, each sub-path (each ``M``) a
stroke, curves sampled to a chord error, and the computed ``stroke-width`` as the strokes' width.

svgelements does the geometry (groups, transforms, units, viewBox, CSS, ``<use>``) and drops
``display: none`` content, ``<defs>``, ``<clipPath>`` and ``<pattern>``; :mod:`.svg_tree` sets
aside masks, markers and symbols before it reads the file; :func:`painted` keeps the shapes whose
outline SVG paints.
"""

from __future__ import annotations

import io
import math
import os

import numpy as np

from .._checks import check_positive
from ..errors import SourceError
from ..strokes import MAX_POINTS, MAX_STROKES, Character, Frame, Stroke, make_character
from .reader import MAX_SVG_BYTES, open_source, reraise
from .svg_tree import check_references, hide_unrendered, parse_tree, to_bytes

__all__ = ["SampleBudget", "load_svg", "painted", "sample_shape"]


def _segment_count(seg, tol: float, label: str) -> int:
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
        raise SourceError(f"{label}: a curve has a control point that is not finite")
    return max(1, math.ceil(math.sqrt(m / (8.0 * tol)))) if m > 0 else 1


class SampleBudget:
    """Points and strokes left before the limits (:data:`MAX_POINTS`, :data:`MAX_STROKES`)."""

    def __init__(self):
        self.points = MAX_POINTS
        self.strokes = 0

    def spend(self, n: int, strokes: int, tol: float, label: str) -> None:
        self.points -= n
        if self.points < 0 or self.strokes + strokes > MAX_STROKES:
            raise SourceError(
                f"{label}: sampling the curves at {tol:.3g} units gives more than {MAX_POINTS} points "
                f"or {MAX_STROKES} strokes; simplify the drawing"
            )


def _subpaths(shape, tol: float, budget: SampleBudget, label: str) -> list[np.ndarray]:
    """The sub-paths of an svgelements ``shape`` sampled to chord error ``tol``, each ``(K, 2)``."""
    import svgelements as se

    strokes: list[list[np.ndarray]] = []
    current: list[np.ndarray] | None = None
    path = shape if isinstance(shape, se.Path) else se.Path(shape)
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
        n = _segment_count(seg, tol, label)
        budget.spend(n, len(strokes), tol, label)
        if n == 1:
            pts = np.array([[seg.end[0], seg.end[1]]], dtype=np.float64)
        else:
            pts = np.asarray(seg.npoint(np.linspace(0.0, 1.0, n + 1)[1:]), dtype=np.float64).reshape(-1, 2)
            pts[-1] = (seg.end[0], seg.end[1])
        current.append(pts)
    budget.strokes += len(strokes)
    return [np.concatenate(s, axis=0) for s in strokes]


def sample_shape(shape, tol: float, label: str = "the shape", budget: SampleBudget | None = None) -> list[np.ndarray]:
    """The sub-paths of one svgelements shape, each ``(K, 2)``, sampled to chord error ``tol``
    (drawing on ``budget`` when several shapes share the limits)."""
    return _subpaths(shape, tol, budget if budget is not None else SampleBudget(), label)


def _svg_strokes(shapes, tol: float, label: str) -> list[Stroke]:
    """One :class:`Stroke` per sub-path of ``shapes``, with the shape's stroke width where it is painted."""
    budget = SampleBudget()
    out = []
    for shape in shapes:
        width = float(shape.stroke_width) if painted(shape) else None
        for pts in _subpaths(shape, tol, budget, label):
            out.append(Stroke(pts, width=None if width is None else np.full(pts.shape[0], width)))
    return out


def _opacity(values) -> float:
    try:
        return float(str(values.get("opacity", "1")).strip())
    except ValueError:
        return 1.0


def painted(shape) -> bool:
    """Whether SVG paints the outline of an svgelements ``shape``.

    Its computed ``stroke`` is a colour that is not fully transparent (``stroke-opacity``
    included), its ``stroke-width`` is positive, and it is visible: ``visibility`` not ``hidden``
    or ``collapse``, ``opacity`` not 0. (``display: none`` content never gets here: svgelements
    drops it.)
    """
    stroke = shape.stroke
    if stroke is None or stroke.value is None or stroke.alpha == 0:
        return False
    width = shape.stroke_width
    if width is None or not float(width) > 0:
        return False
    values = shape.values
    if str(values.get("visibility", "visible")).strip().lower() in ("hidden", "collapse"):
        return False
    return _opacity(values) != 0


def _one_line(text: str) -> str:
    return " ".join(text.split())[:200]


def _parse(source: bytes, label: str):
    """svgelements' reading of the document, after :mod:`.svg_tree` has set aside what SVG does not paint."""
    import svgelements as se

    root = parse_tree(source, label)
    hide_unrendered(root)
    check_references(root, label)
    try:
        return se.SVG.parse(io.BytesIO(to_bytes(root)), reify=True, on_error="raise")
    except ValueError as e:  # bad path data, numbers or lengths
        raise SourceError(f"{label}: not a readable SVG ({_one_line(str(e)) or 'a bad attribute value'})") from None
    except Exception:  # svgelements raises KeyError, IndexError ... on odd but well-formed documents
        raise SourceError(f"{label}: not a readable SVG (an element svgelements cannot interpret)") from None


def _frame_and_tolerance(svg, shapes, label: str, box: float, chord_error: float) -> tuple[Frame | None, float]:
    """The document's frame (when it has a size) and the sampling tolerance in source units."""
    frame = None
    w, h = svg.width, svg.height
    if (
        isinstance(w, (int, float))
        and isinstance(h, (int, float))
        and w > 0
        and h > 0
        and (svg.viewbox is not None or svg.values.get("width"))
    ):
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
    return frame, chord_error * extent / box


@reraise
def load_svg(
    source: bytes | str | os.PathLike,
    *,
    name: str = "",
    label: str = "",
    box: float = 1.0,
    chord_error: float = 0.5e-3,
    all_shapes: bool = False,
) -> Character:
    """Strokes of an SVG document (bytes or a file path), sampled densely; see :mod:`jaxcalli.sources`.

    Only outlines that SVG paints are read (:func:`painted`); ``all_shapes`` takes every shape's
    outline instead, fills and hidden shapes too, as pen-plotter tools do. Strokes of painted
    shapes carry the computed ``stroke-width`` (scaled by the transforms, source units) as width.
    """
    import svgelements as se

    source, name, label = open_source(source, name, label, "SVG", MAX_SVG_BYTES)
    box, chord_error = check_positive(box, "box", "metres"), check_positive(chord_error, "chord_error", "metres")
    # Infinite or huge coordinates make svgelements' arithmetic overflow; the results are
    # checked (finite extents, finite points), so its floating-point warnings are not wanted.
    with np.errstate(all="ignore"):
        svg = _parse(source, label)
        if not isinstance(svg, se.SVG):
            raise SourceError(f"{label}: no <svg> element")
        every = [e for e in svg.elements() if isinstance(e, se.Shape)]
        if not every:
            raise SourceError(f"{label}: no <path> or other shape found")
        shapes = every if all_shapes else [e for e in every if painted(e)]
        if not shapes:
            count = f"its {len(every)} shapes are" if len(every) > 1 else "its one shape is"
            raise SourceError(
                f"{label}: no stroked geometry: {count} filled or hidden (stroke none, visibility hidden or "
                "opacity 0); give the strokes a stroke colour, or read every outline with --svg-all-shapes"
            )
        frame, tol = _frame_and_tolerance(svg, shapes, label, box, chord_error)
        strokes = _svg_strokes(shapes, tol, label)
    return make_character(name, strokes, frame, source=label)
