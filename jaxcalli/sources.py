"""Handwriting sources: built-in KanjiVG characters, SVG, jaxcalli JSON, InkML, Make Me a Hanzi.

Every loader returns :class:`~jaxcalli.strokes.Character` objects in the source's own units with a
:class:`~jaxcalli.strokes.Frame` where the source has one; :mod:`jaxcalli.layout` maps them onto
the board. Every problem with a file is a :class:`~jaxcalli.errors.SourceError` whose message
names the file and says what is wrong.

Formats (``format=`` or detected from the extension, then from the content):

``"svg"``
    Every shape (``<path>``, and also lines, polylines, circles ...) in document order; each
    sub-path (each ``M``) is one stroke. Groups and transforms are applied (svgelements). Curves
    are sampled so that the chord error on the board stays below ``chord_error`` (default
    0.5 mm) for a character box of side ``box`` metres, as a tablet would sample a pen.
``"json"``
    jaxcalli JSON: ``{"name": ..., "strokes": [{"points": [[x, y], ...], "t": [...],
    "pressure": [...]}], "frame": {"width": W, "height": H, "y_down": true}}``; ``t`` (s),
    ``pressure`` (0..1), ``frame`` and ``name`` optional. The frame defaults to y down.
``"inkml"``
    W3C InkML: each ``<trace>`` is a stroke; channels from ``<traceFormat>`` (default ``X Y``);
    ``T`` is read as milliseconds unless its ``units`` say ``s``; ``F`` (force) is divided by the
    channel's ``max`` attribute, or by the largest value when that exceeds 1. Difference-coded
    values (``'`` and ``"`` prefixes) are decoded. No frame: y is taken as down (screen
    convention).
``"mmah"``
    Make Me a Hanzi ``graphics.txt`` lines or hanzi-writer character JSON: the ``medians`` are the
    strokes, in a 1024-unit frame with y up (x 0..1024, y -124..900).
"""

from __future__ import annotations

import functools
import importlib.metadata
import io
import json
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import InputError, SourceError
from .strokes import MAX_POINTS, MAX_STROKES, Character, Frame, Stroke, make_character

__all__ = [
    "FORMATS",
    "MAX_FILE_BYTES",
    "builtin_character",
    "has_builtin",
    "detect_format",
    "load",
    "load_svg",
    "load_json",
    "load_inkml",
    "load_mmah",
]

FORMATS = ("svg", "json", "inkml", "mmah")
#: Largest source file read, in bytes: far above any real character (a KanjiVG file is ~3 kB,
#: a minute of 200 Hz tablet ink ~0.5 MB), far below a 10-million-point file (>= 40 MB).
MAX_FILE_BYTES = 16 * 2**20
#: SVG is parsed in pure Python, so its limit is lower.
MAX_SVG_BYTES = 4 * 2**20

_EXTENSIONS = {".svg": "svg", ".inkml": "inkml", ".ink": "inkml", ".json": "json", ".txt": "mmah"}
_MMAH_FRAME = Frame(width=1024.0, height=1024.0, y_down=False, x0=0.0, y0=-124.0)


# ----------------------------------------------------------------------------- reading bytes


def _read_bytes(path: str | os.PathLike, limit: int = MAX_FILE_BYTES) -> bytes:
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise SourceError(f"{p}: no such file") from None
    except OSError as e:
        raise SourceError(f"{p}: cannot read ({e.strerror or e})") from None
    if p.is_dir():
        raise SourceError(f"{p}: is a folder, not a handwriting file")
    if size > limit:
        raise SourceError(
            f"{p}: file is {size / 2**20:.1f} MiB, more than the limit of {limit / 2**20:.0f} MiB "
            f"(a character has at most {MAX_POINTS} points); simplify or split the input"
        )
    try:
        data = p.read_bytes()
    except OSError as e:
        raise SourceError(f"{p}: cannot read ({e.strerror or e})") from None
    if not data.strip():
        raise SourceError(f"{p}: file is empty")
    return data


def _reraise(fn):
    """Turn an :class:`InputError` from validation into a :class:`SourceError` (same message, which names the file)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SourceError:
            raise
        except InputError as e:
            raise SourceError(str(e)) from None

    return wrapper


def detect_format(path: str | os.PathLike, data: bytes | None = None) -> str:
    """Format of ``path``: from its extension, else from its first bytes. Raises :class:`SourceError`."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext in (".svg", ".inkml", ".ink"):
        return _EXTENSIONS[ext]
    if data is None:
        data = _read_bytes(p)
    head = data.lstrip()[:4096]
    if head.startswith(b"<"):
        low = head.lower()
        if b"<ink" in low:
            return "inkml"
        if b"<svg" in low:
            return "svg"
        raise SourceError(f"{p}: XML that is neither SVG (<svg>) nor InkML (<ink>)")
    if head.startswith(b"{") or head.startswith(b"["):
        if b'"medians"' in data[:2**16] or b'"medians"' in data:
            return "mmah"
        return "json"
    raise SourceError(f"{p}: unknown format; use a .svg, .json, .inkml or Make Me a Hanzi file")


def load(
    path: str | os.PathLike,
    *,
    format: str | None = None,
    box: float = 1.0,
    chord_error: float = 0.5e-3,
) -> list[Character]:
    """Load every character in the handwriting file ``path`` (a list: Make Me a Hanzi files may hold several).

    Args:
        path: the file.
        format: one of :data:`FORMATS`, or ``None`` to detect it.
        box: side of the character box on the board, metres (sets the SVG sampling tolerance).
        chord_error: largest chord error of sampled curves on the board, metres.
    """
    p = Path(path)
    if format is not None and format not in FORMATS:
        raise InputError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
    limit = MAX_SVG_BYTES if (format == "svg" or (format is None and p.suffix.lower() == ".svg")) else MAX_FILE_BYTES
    data = _read_bytes(p, limit)
    fmt = format or detect_format(p, data)
    if fmt == "svg" and len(data) > MAX_SVG_BYTES:  # an SVG without the .svg extension
        _read_bytes(p, MAX_SVG_BYTES)  # raises, with the SVG limit in the message
    if fmt == "svg":
        return [load_svg(data, name=p.stem, label=str(p), box=box, chord_error=chord_error)]
    if fmt == "inkml":
        return [load_inkml(data, name=p.stem, label=str(p))]
    if fmt == "mmah":
        return load_mmah(data, name=p.stem, label=str(p))
    return [load_json(data, name=p.stem, label=str(p))]


# ----------------------------------------------------------------------------- KanjiVG


@functools.lru_cache(maxsize=1)
def _kanjivg_files() -> dict[str, Path]:
    """Map of code point (5 hex digits) to the plain KanjiVG SVG, from the installed distribution."""
    try:
        dist = importlib.metadata.distribution("kanjivg")
    except importlib.metadata.PackageNotFoundError:
        return {}
    out = {}
    for f in dist.files or ():
        parts = f.parts
        if len(parts) >= 2 and parts[-2] == "kanji" and re.fullmatch(r"[0-9a-f]{5}\.svg", parts[-1]):
            out[parts[-1][:5]] = Path(dist.locate_file(f))
    return out


#: Make Me a Hanzi files bundled with jaxcalli for characters KanjiVG lacks (see its README.md).
BUNDLED_HANZI = Path(__file__).parent / "data" / "hanzi"


def _bundled_file(char: str) -> Path | None:
    f = BUNDLED_HANZI / f"{ord(char):05x}.json"
    return f if f.is_file() else None


def has_builtin(char: str) -> bool:
    """Whether ``char`` (one character) is built in (KanjiVG, or a bundled Make Me a Hanzi file)."""
    return len(char) == 1 and (f"{ord(char):05x}" in _kanjivg_files() or _bundled_file(char) is not None)


def builtin_character(char: str, *, box: float = 1.0, chord_error: float = 0.5e-3) -> Character:
    """The built-in strokes of ``char`` (one character).

    From KanjiVG (109-unit frame, y down) when it has the character, else from a Make Me a Hanzi
    file bundled with jaxcalli (:data:`BUNDLED_HANZI`, e.g. the simplified 马; 1024-unit frame,
    y up).
    """
    if not isinstance(char, str) or len(char) != 1:
        raise SourceError(f"built-in characters are looked up one at a time, got {char!r}")
    files = _kanjivg_files()
    bundled = _bundled_file(char)
    if f"{ord(char):05x}" not in files and bundled is not None:
        return load_mmah(_read_bytes(bundled), name=char, label=f"Make Me a Hanzi {char} (bundled)")[0]
    if not files:
        raise SourceError("the kanjivg package is not installed (pip install kanjivg); give a file with `jaxcalli plan FILE`")
    f = files.get(f"{ord(char):05x}")
    if f is None:
        raise SourceError(
            f"{char!r} (U+{ord(char):04X}) is not among the {len(files)} built-in KanjiVG characters; "
            "give its strokes as a file instead: `jaxcalli plan FILE` with an SVG, jaxcalli JSON, "
            "InkML or Make Me a Hanzi file"
        )
    ch = load_svg(_read_bytes(f), name=char, label=f"KanjiVG {char}", box=box, chord_error=chord_error)
    return ch


# ----------------------------------------------------------------------------- SVG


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


def _open_source(source, name: str, label: str, kind: str, limit: int = MAX_FILE_BYTES) -> tuple[bytes, str, str]:
    """A loader's input as ``(bytes, name, label)``: a path is read (at most ``limit`` bytes) and
    names the character and the messages unless ``name`` / ``label`` are given."""
    if not isinstance(source, bytes):
        label = label or str(source)
        name = name or Path(source).stem
        source = _read_bytes(source, limit)
    return source, name, label or name or kind


@_reraise
def load_svg(
    source: bytes | str | os.PathLike,
    *,
    name: str = "",
    label: str = "",
    box: float = 1.0,
    chord_error: float = 0.5e-3,
) -> Character:
    """Strokes of an SVG document (bytes or a file path), sampled densely; see the module doc."""
    import svgelements as se

    source, name, label = _open_source(source, name, label, "SVG", MAX_SVG_BYTES)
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


# ----------------------------------------------------------------------------- JSON


def _parse_json(data: bytes, label: str):
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise SourceError(f"{label}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        return [json.loads(text)]
    except json.JSONDecodeError as e:
        if e.msg != "Extra data":
            raise SourceError(f"{label}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    out = []  # JSON lines (Make Me a Hanzi graphics.txt)
    for k, line in enumerate(text.splitlines()):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise SourceError(f"{label}: line {k + 1} is not valid JSON ({e.msg}, column {e.colno})") from None
    return out


def _number(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SourceError(f"{what} must be a number, got {json.dumps(v)[:40]}")
    return float(v)


def _check_pairs(pts, where: str, label: str, total: int) -> int:
    """Check a JSON list of ``[x, y]`` number pairs; returns the running point count."""
    total += len(pts)
    if total > MAX_POINTS:
        raise SourceError(f"{label}: more than {MAX_POINTS} points in all; simplify the input")
    for j, p in enumerate(pts):
        if not (isinstance(p, list) and len(p) == 2):
            raise SourceError(f"{where}, point {j}: expected [x, y], got {json.dumps(p)[:40]}")
        _number(p[0], f"{where}, point {j}: x")
        _number(p[1], f"{where}, point {j}: y")
    return total


@_reraise
def load_json(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> Character:
    """A jaxcalli JSON character (bytes or a file path); see the module doc for the format."""
    source, name, label = _open_source(source, name, label, "JSON")
    docs = _parse_json(source, label)
    if len(docs) != 1:
        raise SourceError(f"{label}: expected one JSON object, found {len(docs)}")
    doc = docs[0]
    if not isinstance(doc, dict):
        raise SourceError(f"{label}: expected a JSON object with \"strokes\", got {type(doc).__name__}")
    if "strokes" not in doc:
        raise SourceError(f"{label}: no \"strokes\" key (expected {{\"strokes\": [{{\"points\": [[x, y], ...]}}]}})")
    strokes = doc["strokes"]
    if not isinstance(strokes, list):
        raise SourceError(f"{label}: \"strokes\" must be a list")
    if len(strokes) > MAX_STROKES:
        raise SourceError(f"{label}: {len(strokes)} strokes is more than the limit of {MAX_STROKES}")
    out = []
    total = 0
    for i, s in enumerate(strokes):
        where = f"{label}: stroke {i}"
        if not isinstance(s, dict) or "points" not in s:
            raise SourceError(f"{where}: expected an object with \"points\": [[x, y], ...]")
        pts = s["points"]
        if not isinstance(pts, list):
            raise SourceError(f"{where}: \"points\" must be a list of [x, y] pairs")
        total = _check_pairs(pts, where, label, total)
        extras = {}
        for key in ("t", "pressure"):
            v = s.get(key)
            if v is not None:
                if not isinstance(v, list):
                    raise SourceError(f"{where}: \"{key}\" must be a list of numbers")
                extras[key] = [_number(x, f"{where}, point {j}: {key}") for j, x in enumerate(v)]
        out.append(Stroke(pts, extras.get("t"), extras.get("pressure")))
    frame = None
    fr = doc.get("frame")
    if fr is not None:
        if not isinstance(fr, dict) or "width" not in fr or "height" not in fr:
            raise SourceError(f"{label}: \"frame\" must be {{\"width\": W, \"height\": H, \"y_down\": true}}")
        y_down = fr.get("y_down", True)
        if not isinstance(y_down, bool):
            raise SourceError(f"{label}: frame \"y_down\" must be true or false")
        frame = Frame(
            _number(fr["width"], f"{label}: frame width"),
            _number(fr["height"], f"{label}: frame height"),
            y_down,
            _number(fr.get("x0", 0.0), f"{label}: frame x0"),
            _number(fr.get("y0", 0.0), f"{label}: frame y0"),
        )
    nm = doc.get("name", name)
    if not isinstance(nm, str):
        raise SourceError(f"{label}: \"name\" must be a string")
    return make_character(nm or name, out, frame, source=label)


# ----------------------------------------------------------------------------- Make Me a Hanzi


@_reraise
def load_mmah(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> list[Character]:
    """Characters of a Make Me a Hanzi ``graphics.txt`` (JSON lines) or hanzi-writer JSON file."""
    source, name, label = _open_source(source, name, label, "Make Me a Hanzi")
    docs = _parse_json(source, label)
    out = []
    total = 0
    for k, doc in enumerate(docs):
        where = label if len(docs) == 1 else f"{label}: line {k + 1}"
        if not isinstance(doc, dict) or "medians" not in doc:
            raise SourceError(f"{where}: expected an object with \"medians\" (Make Me a Hanzi format)")
        med = doc["medians"]
        if not isinstance(med, list):
            raise SourceError(f"{where}: \"medians\" must be a list of polylines")
        strokes = []
        for i, m in enumerate(med):
            if not isinstance(m, list):
                raise SourceError(f"{where}: median {i} must be a list of [x, y] pairs")
            total = _check_pairs(m, f"{where}: stroke {i}", label, total)
            strokes.append(Stroke(m))
        nm = doc.get("character", name if len(docs) == 1 else f"{name}-{k + 1}")
        if not isinstance(nm, str):
            raise SourceError(f"{where}: \"character\" must be a string")
        out.append(make_character(nm, strokes, _MMAH_FRAME, source=where))
    if not out:
        raise SourceError(f"{label}: no characters found")
    return out


# ----------------------------------------------------------------------------- InkML


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


_INK_TOKEN = re.compile(r"([!'\"]?)\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[TF*?])")


def _decode_trace(text: str, nch: int, where: str) -> np.ndarray:
    """Values of one ``<trace>``: points separated by commas, values by spaces, with ``!`` / ``'`` / ``"`` prefixes."""
    rows = []
    mode = ["!"] * nch
    prev = [0.0] * nch  # last value
    vel = [0.0] * nch  # last first difference
    for j, chunk in enumerate(text.split(",")):
        chunk = chunk.strip()
        if not chunk:
            if j == 0 and text.strip() == "":
                break
            raise SourceError(f"{where}, point {j}: empty point")
        toks = _INK_TOKEN.findall(chunk)
        if "".join(p + v for p, v in toks).replace(" ", "") != re.sub(r"\s+", "", chunk):
            raise SourceError(f"{where}, point {j}: cannot read {chunk[:40]!r}")
        if len(toks) < min(2, nch) or len(toks) > nch:
            raise SourceError(f"{where}, point {j}: expected {nch} values, got {len(toks)}")
        row = []
        for c, (prefix, tok) in enumerate(toks):
            if tok in "TF*?":
                raise SourceError(f"{where}, point {j}: boolean/wildcard values are not supported")
            v = float(tok)
            if prefix:
                mode[c] = prefix
            if mode[c] == "!" or j == 0:
                new = v
                vel[c] = 0.0 if j == 0 else new - prev[c]
            elif mode[c] == "'":
                vel[c] = v
                new = prev[c] + v
            else:
                vel[c] = vel[c] + v
                new = prev[c] + vel[c]
            prev[c] = new
            row.append(new)
        row += [math.nan] * (nch - len(row))
        rows.append(row)
    if not rows:
        raise SourceError(f"{where}: the trace is empty")
    return np.array(rows, dtype=np.float64)


@_reraise
def load_inkml(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> Character:
    """Strokes of an InkML document (bytes or a file path); see the module doc."""
    source, name, label = _open_source(source, name, label, "InkML")
    try:
        root = ET.fromstring(source)
    except ET.ParseError as e:
        raise SourceError(f"{label}: not well-formed XML ({e})") from None
    if _local(root.tag) != "ink":
        raise SourceError(f"{label}: root element is <{_local(root.tag)}>, expected <ink>")
    names, units, maxima = ["X", "Y"], {}, {}
    for el in root.iter():
        if _local(el.tag) == "traceFormat":
            chans = [c for c in el if _local(c.tag) == "channel"]
            if chans:
                names = [c.get("name", "") for c in chans]
                units = {c.get("name"): (c.get("units") or "").lower() for c in chans}
                maxima = {c.get("name"): c.get("max") for c in chans}
            break
    if "X" not in names or "Y" not in names:
        raise SourceError(f"{label}: the traceFormat has no X and Y channels (has {' '.join(names)})")
    ix, iy = names.index("X"), names.index("Y")
    it = names.index("T") if "T" in names else None
    iF = names.index("F") if "F" in names else None
    strokes = []
    total = 0
    traces = [el for el in root.iter() if _local(el.tag) == "trace"]
    if len(traces) > MAX_STROKES:
        raise SourceError(f"{label}: {len(traces)} traces is more than the limit of {MAX_STROKES}")
    for i, tr in enumerate(traces):
        where = f"{label}: stroke {i}"
        text = tr.text or ""
        total += text.count(",") + 1
        if total > MAX_POINTS:
            raise SourceError(f"{label}: more than {MAX_POINTS} points in all; simplify the input")
        v = _decode_trace(text, len(names), where)
        pts = v[:, [ix, iy]]
        t = None
        if it is not None and not np.isnan(v[:, it]).any():
            scale = 1.0 if units.get("T") in ("s", "sec", "second", "seconds") else 1e-3
            t = v[:, it] * scale
        pr = None
        if iF is not None and not np.isnan(v[:, iF]).any():
            f = v[:, iF]
            fmax = maxima.get("F")
            try:
                fmax = float(fmax) if fmax is not None else None
            except ValueError:
                raise SourceError(f"{label}: channel F has max={fmax!r}, not a number") from None
            if fmax is None or not fmax > 0:
                fmax = max(1.0, float(np.nanmax(f))) if np.isfinite(f).all() else 1.0
            pr = f / fmax
        strokes.append(Stroke(pts, t, pr))
    if not strokes:
        raise SourceError(f"{label}: no <trace> elements")
    return make_character(name, strokes, None, source=label)
