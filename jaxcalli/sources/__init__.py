"""Handwriting sources: built-in KanjiVG characters, SVG, jaxcalli JSON, InkML, Make Me a Hanzi.

One module a format (:mod:`.svg`, :mod:`.jaxcalli_json`, :mod:`.inkml`, :mod:`.mmah`), the
built-in characters in :mod:`.kanjivg`, and what they share (reading with a size limit, JSON,
number checks) in :mod:`.reader`; this module detects the format and dispatches.

Every loader returns :class:`~jaxcalli.strokes.Character` objects in the source's own units with a
:class:`~jaxcalli.strokes.Frame` where the source has one; :mod:`jaxcalli.layout` maps them onto
the board. Every problem with a file is a :class:`~jaxcalli.errors.SourceError` whose message
names the file and says what is wrong.

Formats (``format=`` or detected from the extension, then from the content):

``"svg"``
    Read as drawn: every shape (``<path>``, and also lines, polylines, circles ...) whose outline
    SVG paints, in document order; each sub-path (each ``M``) is one stroke, with the computed
    ``stroke-width`` (transforms applied) as its width. Fills (``stroke`` none), hidden shapes
    (``display: none``, ``visibility: hidden``, hidden Inkscape layers, ``opacity: 0``) and what
    is painted only by reference (``<defs>``, clip paths, masks, markers, symbols) are not
    strokes; ``<use>`` is followed. ``all_shapes=True`` takes every outline instead, as
    pen-plotter tools do. Groups and transforms are applied (svgelements). Curves are sampled so
    that the chord error on the board stays below ``chord_error`` (default 0.5 mm) for a
    character box of side ``box`` metres, as a tablet would sample a pen.
``"json"``
    jaxcalli JSON: ``{"name": ..., "strokes": [{"points": [[x, y], ...], "t": [...],
    "pressure": [...], "width": [...]}], "frame": {"width": W, "height": H, "y_down": true}}``;
    ``t`` (s), ``pressure`` (0..1), ``width`` (ink width at each point, source units), ``frame``
    and ``name`` optional. The frame defaults to y down.
``"inkml"``
    W3C InkML: each ``<trace>`` is a stroke; channels from ``<traceFormat>`` (default ``X Y``);
    ``T`` is read as milliseconds unless its ``units`` say ``s``; ``F`` (force) is divided by the
    channel's ``max`` attribute, or by the largest value when that exceeds 1. Difference-coded
    values (``'`` and ``"`` prefixes) are decoded. No frame: y is taken as down (screen
    convention).
``"mmah"``
    Make Me a Hanzi ``graphics.txt`` lines or hanzi-writer character JSON: the ``medians`` are the
    strokes, in a 1024-unit frame with y up (x 0..1024, y -124..900). Where the ``strokes``
    outlines are given (one SVG path per median), each median point's width is twice its
    distance to its stroke's outline (0 outside it).
"""

from __future__ import annotations

import os
from pathlib import Path

from .._checks import check_path
from ..errors import InputError, SourceError
from ..strokes import Character
from .inkml import load_inkml
from .jaxcalli_json import load_json
from .kanjivg import BUNDLED_HANZI, builtin_character, has_builtin, kanjivg_files
from .mmah import load_mmah
from .reader import MAX_FILE_BYTES, MAX_SVG_BYTES, read_bytes
from .svg import load_svg

__all__ = [
    "FORMATS",
    "MAX_FILE_BYTES",
    "MAX_SVG_BYTES",
    "BUNDLED_HANZI",
    "builtin_character",
    "has_builtin",
    "kanjivg_files",
    "detect_format",
    "load",
    "load_svg",
    "load_json",
    "load_inkml",
    "load_mmah",
]

FORMATS = ("svg", "json", "inkml", "mmah")
_kanjivg_files = kanjivg_files  # the name tests/test_sources.py knows

_EXTENSIONS = {".svg": "svg", ".inkml": "inkml", ".ink": "inkml", ".json": "json", ".txt": "mmah"}


def detect_format(path: str | os.PathLike, data: bytes | None = None) -> str:
    """Format of ``path``: from its extension, else from its first bytes. Raises :class:`SourceError`."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext in (".svg", ".inkml", ".ink"):
        return _EXTENSIONS[ext]
    if data is None:
        data = read_bytes(p)
    head = data.lstrip()[:4096]
    if head.startswith(b"<"):
        low = head.lower()
        if b"<ink" in low:
            return "inkml"
        if b"<svg" in low:
            return "svg"
        raise SourceError(f"{p}: XML that is neither SVG (<svg>) nor InkML (<ink>)")
    if head.startswith(b"{") or head.startswith(b"["):
        if b'"medians"' in data[: 2**16] or b'"medians"' in data:
            return "mmah"
        return "json"
    raise SourceError(f"{p}: unknown format; use a .svg, .json, .inkml or Make Me a Hanzi file")


def load(
    path: str | os.PathLike, *, format: str | None = None, box: float = 1.0, chord_error: float = 0.5e-3, all_shapes: bool = False
) -> list[Character]:
    """Load every character in the handwriting file ``path`` (a list: Make Me a Hanzi files may hold several).

    Args:
        path: the file.
        format: one of :data:`FORMATS`, or ``None`` to detect it.
        box: side of the character box on the board, metres (sets the SVG sampling tolerance).
        chord_error: largest chord error of sampled curves on the board, metres.
        all_shapes: SVG only: take every shape's outline, not just the painted strokes.
    """
    p = Path(check_path(path))
    if format is not None and format not in FORMATS:
        raise InputError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
    limit = MAX_SVG_BYTES if (format == "svg" or (format is None and p.suffix.lower() == ".svg")) else MAX_FILE_BYTES
    data = read_bytes(p, limit)
    fmt = format or detect_format(p, data)
    if fmt == "svg" and len(data) > MAX_SVG_BYTES:  # an SVG without the .svg extension
        read_bytes(p, MAX_SVG_BYTES)  # raises, with the SVG limit in the message
    if fmt == "svg":
        return [load_svg(data, name=p.stem, label=str(p), box=box, chord_error=chord_error, all_shapes=all_shapes)]
    if fmt == "inkml":
        return [load_inkml(data, name=p.stem, label=str(p))]
    if fmt == "mmah":
        return load_mmah(data, name=p.stem, label=str(p))
    return [load_json(data, name=p.stem, label=str(p))]
