"""jaxcalli JSON: ``{"strokes": [{"points": [[x, y], ...], "t": [...], "pressure": [...], "width": [...]}], "frame": ...}``."""

from __future__ import annotations

import os

from ..errors import SourceError
from ..strokes import MAX_STROKES, Character, Frame, Stroke, make_character
from .reader import check_pairs, json_kind, number, open_source, parse_json, reraise

__all__ = ["load_json"]


def _frame(fr, label: str) -> Frame:
    if not isinstance(fr, dict) or "width" not in fr or "height" not in fr:
        raise SourceError(f'{label}: "frame" must be {{"width": W, "height": H, "y_down": true}}')
    y_down = fr.get("y_down", True)
    if not isinstance(y_down, bool):
        raise SourceError(f'{label}: frame "y_down" must be true or false')
    return Frame(
        number(fr["width"], f"{label}: frame width"),
        number(fr["height"], f"{label}: frame height"),
        y_down,
        number(fr.get("x0", 0.0), f"{label}: frame x0"),
        number(fr.get("y0", 0.0), f"{label}: frame y0"),
    )


def _stroke(s, where: str, label: str, total: int) -> tuple[Stroke, int]:
    if not isinstance(s, dict) or "points" not in s:
        raise SourceError(f'{where}: expected an object with "points": [[x, y], ...]')
    pts = s["points"]
    if not isinstance(pts, list):
        raise SourceError(f'{where}: "points" must be a list of [x, y] pairs')
    total = check_pairs(pts, where, label, total)
    extras = {}
    for key in ("t", "pressure", "width"):
        v = s.get(key)
        if v is not None:
            if not isinstance(v, list):
                raise SourceError(f'{where}: "{key}" must be a list of numbers')
            extras[key] = [number(x, f"{where}, point {j}: {key}") for j, x in enumerate(v)]
    # lists for now: make_character checks them and makes the arrays
    return Stroke(pts, extras.get("t"), extras.get("pressure"), extras.get("width")), total  # type: ignore[arg-type]


@reraise
def load_json(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> Character:
    """A jaxcalli JSON character (bytes or a file path); see :mod:`jaxcalli.sources` for the format."""
    source, name, label = open_source(source, name, label, "JSON")
    docs = parse_json(source, label)
    if len(docs) != 1:
        raise SourceError(f"{label}: expected one JSON object, found {len(docs)}")
    doc = docs[0]
    if not isinstance(doc, dict):
        raise SourceError(f'{label}: expected a JSON object with "strokes", got {json_kind(doc)}')
    if "strokes" not in doc:
        raise SourceError(f'{label}: no "strokes" key (expected {{"strokes": [{{"points": [[x, y], ...]}}]}})')
    strokes = doc["strokes"]
    if not isinstance(strokes, list):
        raise SourceError(f'{label}: "strokes" must be a list')
    if len(strokes) > MAX_STROKES:
        raise SourceError(f"{label}: {len(strokes)} strokes is more than the limit of {MAX_STROKES}")
    out = []
    total = 0
    for i, s in enumerate(strokes):
        stroke, total = _stroke(s, f"{label}: stroke {i}", label, total)
        out.append(stroke)
    fr = doc.get("frame")
    frame = None if fr is None else _frame(fr, label)
    nm = doc.get("name", name)
    if not isinstance(nm, str):
        raise SourceError(f'{label}: "name" must be a string')
    return make_character(nm or name, out, frame, source=label)
