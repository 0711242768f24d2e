"""The pad's requests: parsing and validating what the page sends, before any planning.

A plan or save request is one UTF-8 JSON object::

    {"characters": [{"name": "光",
                     "strokes": [{"points": [[x, y], ...], "t": [s, ...] | null,
                                  "pressure": [0..1, ...] | null, "pointer": "pen" | "touch" | "mouse"}],
                     "frame": {"width": 1000, "height": 1000, "y_down": true}}, ...],
     "options": {"box": m, "writing_speed": m/s, "resegment": bool, "max_accel": m/s^2 | null}}

Each character is checked by the same code, with the same limits, as a jaxcalli JSON file
(:func:`jaxcalli.sources.load_json`: at most :data:`~jaxcalli.strokes.MAX_STROKES` strokes and
:data:`~jaxcalli.strokes.MAX_POINTS` points, finite coordinates, strictly increasing times,
pressure in [0, 1]); the body is at most :data:`~jaxcalli.sources.MAX_FILE_BYTES`. Names become
file stems as they are, so a name must already be one (:func:`jaxcalli._files.safe_name` leaves it
unchanged: letters, digits, ``-`` and ``_``) and cannot leave the output folder. Every problem is a
:class:`PadRequestError` whose message names the field and what to change.
"""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any, NamedTuple

from .._files import safe_name
from ..errors import InputError
from ..sources import MAX_FILE_BYTES, load_json
from ..strokes import MAX_POINTS, MAX_STROKES, Character

__all__ = [
    "MAX_BODY_BYTES",
    "MAX_CHARACTERS",
    "MAX_NAME_LENGTH",
    "OPTION_RANGES",
    "PadRequest",
    "PadRequestError",
    "parse_json_body",
    "parse_plan_request",
    "strokes_document",
]

#: Largest request body, bytes: the limit of the handwriting file loaders.
MAX_BODY_BYTES = MAX_FILE_BYTES
#: Most characters in one request ("plan all").
MAX_CHARACTERS = 16
#: Longest character name (a file stem).
MAX_NAME_LENGTH = 64
#: The page's options and their ranges: name -> (lowest, highest, unit). Wider values are refused:
#: a tiny writing speed or a huge box would make a flight of hours and arrays to match.
OPTION_RANGES = {"box": (0.05, 5.0, "m"), "writing_speed": (0.01, 2.0, "m/s"), "max_accel": (0.01, 50.0, "m/s²")}
POINTERS = ("pen", "touch", "mouse")

_REQUEST_KEYS = {"characters", "options"}
_CHARACTER_KEYS = {"name", "strokes", "frame"}
_STROKE_KEYS = {"points", "t", "pressure", "pointer"}
_OPTION_KEYS = {"box", "writing_speed", "resegment", "max_accel"}


class PadRequestError(InputError):
    """A request the pad refuses; ``status`` is the HTTP status to answer with (4xx)."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


class PadRequest(NamedTuple):
    """A validated plan or save request.

    Attributes:
        characters: the characters in pad units (validated like a file), in order.
        documents: each character as the jaxcalli JSON document that ``jaxcalli plan`` reads.
        options: the page's options (only the keys given), validated.
        key: a digest of the characters and options: equal requests have equal keys.
    """

    characters: tuple[Character, ...]
    documents: tuple[dict, ...]
    options: dict
    key: str


def _refuse_constant(name: str):
    raise PadRequestError(f"the request holds {name}, which is not a JSON number; send finite numbers")


def parse_json_body(body: bytes) -> Any:
    """Decode a request body (UTF-8 JSON, at most :data:`MAX_BODY_BYTES`); refuses NaN and Infinity."""
    if len(body) > MAX_BODY_BYTES:
        raise PadRequestError(f"the request is {len(body)} bytes, more than the limit of {MAX_BODY_BYTES}", 413)
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as e:
        raise PadRequestError(f"the request is not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as e:
        raise PadRequestError(f"the request is not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    except RecursionError:
        raise PadRequestError("the request is not valid JSON (nested too deeply)") from None


def _object(value: Any, what: str, allowed: set[str]) -> dict:
    if not isinstance(value, dict):
        raise PadRequestError(f"{what} must be a JSON object, got {type(value).__name__}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise PadRequestError(f"{what}: unknown field {unknown[0]!r} (expected {', '.join(sorted(allowed))})")
    return value


def check_name(name: Any, what: str) -> str:
    """``name`` if it is a usable file stem (see the module doc), else :class:`PadRequestError`."""
    if not isinstance(name, str) or not name:
        raise PadRequestError(f"{what}: give a name (letters, digits, - and _), got {json.dumps(name)[:40]}")
    if len(name) > MAX_NAME_LENGTH:
        raise PadRequestError(f"{what}: the name is {len(name)} characters long, more than {MAX_NAME_LENGTH}")
    if safe_name(name) != name:
        raise PadRequestError(f"{what}: name {name[:40]!r} cannot be a file name; use letters, digits, - and _ only")
    return name


def _check_stroke(stroke: Any, where: str) -> tuple[dict, int]:
    """The stroke without its ``pointer`` (the loader's fields), and its point count."""
    s = _object(stroke, where, _STROKE_KEYS)
    pointer = s.get("pointer")
    if pointer is not None and pointer not in POINTERS:
        raise PadRequestError(f"{where}: pointer must be one of {', '.join(POINTERS)}, got {json.dumps(pointer)[:40]}")
    if pointer == "mouse" and s.get("pressure") is not None:
        raise PadRequestError(f'{where}: a mouse stroke has no pressure; send "pressure": null')
    points = s.get("points")
    n = len(points) if isinstance(points, list) else 0
    return {k: s[k] for k in ("points", "t", "pressure") if k in s}, n


def _check_character(doc: Any, i: int) -> tuple[Character, dict]:
    what = f"character {i}"
    d = _object(doc, what, _CHARACTER_KEYS)
    name = check_name(d.get("name"), what)
    strokes = d.get("strokes")
    if not isinstance(strokes, list) or not strokes:
        raise PadRequestError(f'{what} ({name}): "strokes" must be a list of at least one stroke')
    if len(strokes) > MAX_STROKES:
        raise PadRequestError(f"{what} ({name}): {len(strokes)} strokes is more than the limit of {MAX_STROKES}")
    plain, total = [], 0
    for j, s in enumerate(strokes):
        p, n = _check_stroke(s, f"{what} ({name}), stroke {j}")
        total += n
        if total > MAX_POINTS:
            raise PadRequestError(f"{what} ({name}): more than {MAX_POINTS} points in all; simplify the input")
        plain.append(p)
    loader_doc = {"name": name, "strokes": plain, **({"frame": d["frame"]} if d.get("frame") is not None else {})}
    try:  # the file loader's own checks, on the same JSON
        ch = load_json(json.dumps(loader_doc).encode("utf-8"), name=name, label=f"{what} ({name})")
    except InputError as e:
        raise PadRequestError(str(e)) from None
    pointers = [s.get("pointer") for s in strokes]
    return ch, strokes_document(ch, pointers)


def _check_options(value: Any) -> dict:
    if value is None:
        return {}
    o = _object(value, "options", _OPTION_KEYS)
    out: dict = {}
    for key, v in o.items():
        if key == "resegment":
            if not isinstance(v, bool):
                raise PadRequestError(f"options.resegment must be true or false, got {json.dumps(v)[:40]}")
            out[key] = v
            continue
        if v is None and key == "max_accel":
            out[key] = None
            continue
        lo, hi, unit = OPTION_RANGES[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
            raise PadRequestError(f"options.{key} must be a number from {lo:g} to {hi:g} {unit}, got {json.dumps(v)[:40]}")
        out[key] = float(v)
    return out


def parse_plan_request(body: bytes) -> PadRequest:
    """Parse and validate a plan or save request body (see the module doc)."""
    doc = _object(parse_json_body(body), "the request", _REQUEST_KEYS)
    chars = doc.get("characters")
    if not isinstance(chars, list) or not chars:
        raise PadRequestError('"characters" must be a list of at least one character')
    if len(chars) > MAX_CHARACTERS:
        raise PadRequestError(f"{len(chars)} characters is more than the limit of {MAX_CHARACTERS} in one request")
    checked = [_check_character(c, i) for i, c in enumerate(chars)]
    names = [ch.name for ch, _ in checked]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise PadRequestError(f"character {i}: the name {n!r} is used twice; give each character its own name")
    options = _check_options(doc.get("options"))
    documents = tuple(d for _, d in checked)
    key = hashlib.sha256(json.dumps([documents, options], sort_keys=True).encode("utf-8")).hexdigest()[:32]
    return PadRequest(tuple(ch for ch, _ in checked), documents, options, key)


def strokes_document(ch: Character, pointers: list | None = None) -> dict:
    """``ch`` as a jaxcalli JSON document (``NAME.strokes.json``, read by ``jaxcalli plan``)."""
    strokes = []
    for j, s in enumerate(ch.strokes):
        d = {
            "points": s.points.tolist(),
            "t": None if s.t is None else s.t.tolist(),
            "pressure": None if s.pressure is None else s.pressure.tolist(),
        }
        if pointers is not None and pointers[j] is not None:
            d["pointer"] = pointers[j]
        strokes.append(d)
    doc: dict = {"name": ch.name, "strokes": strokes}
    if ch.frame is not None:
        f = ch.frame
        doc["frame"] = {"width": f.width, "height": f.height, "y_down": f.y_down, "x0": f.x0, "y0": f.y0}
    return doc
