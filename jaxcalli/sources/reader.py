"""What every loader shares: reading a file with a size limit, opening a source, JSON and XML
parsing with a nesting limit, number checks, and turning validation errors into
:class:`~jaxcalli.errors.SourceError`.

Nesting is measured before a parser runs: Python's JSON parser recurses once a level and the XML
tools that follow ElementTree (its serialiser, svgelements) do too, so a file of 100,000 nested
brackets or groups would otherwise end in a recursion error. The JSON scan is vectorised (the
strings blanked by one regular expression, then a running sum of the brackets); the XML one
reads the document in chunks and stops at the first element nested too deep.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from ..errors import InputError, SourceError
from ..limits import MAX_FILE_BYTES, MAX_JSON_DEPTH, MAX_POINTS, MAX_SVG_BYTES, MAX_XML_DEPTH

if TYPE_CHECKING:
    from collections.abc import Iterator

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_SVG_BYTES",
    "read_bytes",
    "open_source",
    "reraise",
    "json_depth",
    "loads_json",
    "parse_json",
    "parse_xml",
    "local_name",
    "json_kind",
    "preview",
    "number",
    "check_pairs",
]


def read_bytes(path: str | os.PathLike, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of ``path``; raises :class:`SourceError` if it is missing, a folder, empty or over ``limit``."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise SourceError(f"{p}: no such file") from None
    except OSError as e:
        raise SourceError(f"{p}: cannot read ({e.strerror or 'unreadable'})") from None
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
        raise SourceError(f"{p}: cannot read ({e.strerror or 'unreadable'})") from None
    if not data.strip():
        raise SourceError(f"{p}: file is empty")
    return data


def open_source(source, name: str, label: str, kind: str, limit: int = MAX_FILE_BYTES) -> tuple[bytes, str, str]:
    """A loader's input as ``(bytes, name, label)``: a path is read (at most ``limit`` bytes) and
    names the character and the messages unless ``name`` / ``label`` are given."""
    if not isinstance(source, bytes):
        label = label or str(source)
        name = name or Path(source).stem
        source = read_bytes(source, limit)
    return source, name, label or name or kind


def reraise(fn):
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


_JSON_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"')
_OPEN = np.zeros(256, dtype=np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1
_SCAN_CHUNK = 2**20


def json_depth(data: bytes) -> int:
    """Deepest nesting of arrays and objects in the JSON text ``data`` that a parser would reach.

    Brackets inside strings do not count; the scan stops where the brackets close more than they
    opened (a parser stops there too, with a syntax error).
    """
    steps = _OPEN[np.frombuffer(_JSON_STRING.sub(b'""', data), dtype=np.uint8)]
    depth, deepest = 0, 0
    for k in range(0, steps.size, _SCAN_CHUNK):
        run = depth + np.cumsum(steps[k : k + _SCAN_CHUNK], dtype=np.int64)
        if run.size == 0:
            break
        below = np.flatnonzero(run < 0)
        if below.size:
            return max(deepest, int(run[: below[0]].max(initial=0)))
        deepest = max(deepest, int(run.max()))
        depth = int(run[-1])
    return deepest


def loads_json(data: bytes, label: str, error: type[InputError] = SourceError):
    """One JSON document from ``data``, after checking its nesting (:data:`MAX_JSON_DEPTH`).

    Raises ``error`` (naming ``label``) for text that is not UTF-8, too deeply nested or not JSON;
    :class:`json.JSONDecodeError` is left to the caller when it is only "Extra data" (JSON lines).
    """
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(f"{label}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    depth = json_depth(data)
    if depth > MAX_JSON_DEPTH:
        raise error(f"{label}: JSON nested deeper than {MAX_JSON_DEPTH} levels (found {depth}); not a jaxcalli file")
    return _loads(text, label, error)


def _loads(text: str, label: str, error: type[InputError]):
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        if e.msg == "Extra data":
            raise
        raise error(f"{label}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    except ValueError:  # an integer of more than sys.get_int_max_str_digits() digits
        raise error(f"{label}: not valid JSON (a number with more than {sys.get_int_max_str_digits()} digits)") from None


def parse_json(data: bytes, label: str) -> list:
    """The JSON document(s) of ``data``: one document, or one per line for JSON lines files."""
    try:
        return [loads_json(data, label)]
    except json.JSONDecodeError:  # "Extra data": JSON lines (Make Me a Hanzi graphics.txt)
        pass
    out = []
    for k, line in enumerate(data.decode("utf-8-sig").splitlines()):
        if line.strip():
            try:
                out.append(_loads(line, label, SourceError))
            except json.JSONDecodeError as e:
                raise SourceError(f"{label}: line {k + 1} is not valid JSON ({e.msg}, column {e.colno})") from None
    return out


def json_kind(value) -> str:
    """What a JSON value is, in JSON's words ("an object", "a list", "a string", ...)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    for kinds, name in ((dict, "an object"), (list, "a list"), (str, "a string"), ((int, float), "a number")):
        if isinstance(value, kinds):
            return name
    return "a value"  # pragma: no cover - json.loads makes nothing else


def _xml_message(e: ET.ParseError) -> str:
    line, column = getattr(e, "position", (0, 0))
    where = f"line {line}, column {column}"
    text = " ".join(str(e).split())
    if "amplification" in text:
        return f"its XML entities expand too far, at {where}; entity expansion is limited"
    if "undefined entity" in text:
        return f"an XML entity it does not define, at {where}; external entities are never read"
    return f"not well-formed XML: {text}"


def local_name(tag) -> str:
    """``{namespace}name`` -> ``name`` (comments and processing instructions have no name)."""
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def parse_xml(data: bytes, label: str, what: str = "XML") -> ET.Element:
    """The root element of the XML ``data``, refusing nesting deeper than :data:`MAX_XML_DEPTH`.

    External entities are never fetched (expat has no handler for them) and entity expansion is
    bounded by expat's amplification limit; both, like a syntax error, raise :class:`SourceError`
    naming ``label``: "``label``: not a readable ``what`` (...)".
    """
    parser: ET.XMLPullParser[ET.Element] = ET.XMLPullParser(events=("start", "end"))
    depth, root = 0, None
    try:
        for k in range(0, len(data) or 1, 2**16):
            parser.feed(data[k : k + 2**16])
            # (event, element) pairs: no namespace events were asked for
            for event, el in cast("Iterator[tuple[str, ET.Element]]", parser.read_events()):
                root = el if root is None else root
                depth += 1 if event == "start" else -1
                if depth > MAX_XML_DEPTH:
                    raise SourceError(f"{label}: elements nested deeper than {MAX_XML_DEPTH} levels, the limit for {what} files")
        parser.close()
    except SourceError:
        raise
    except ET.ParseError as e:
        raise SourceError(f"{label}: not a readable {what} ({_xml_message(e)})") from None
    except (LookupError, ValueError):  # an unknown or multi-byte encoding in the XML declaration
        head = data[:120].split(b"?>")[0].decode("ascii", "replace")
        raise SourceError(
            f"{label}: not a readable {what} (its XML declaration names an encoding that "
            f"cannot be read: {' '.join(head.split())[:80]!r}; use UTF-8)"
        ) from None
    if root is None:  # pragma: no cover - expat reports "no element found" first
        raise SourceError(f"{label}: not a readable {what} (no element found)")
    return root


def number(v, what: str) -> float:
    """``v`` as a float; raises :class:`SourceError` naming ``what`` unless it is a JSON number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SourceError(f"{what} must be a number, got {preview(v)}")
    try:
        return float(v)
    except OverflowError:  # an integer of hundreds of digits
        raise SourceError(f"{what} is a number too large for a coordinate ({len(str(v))} digits)") from None


def check_pairs(pts, where: str, label: str, total: int) -> int:
    """Check a JSON list of ``[x, y]`` number pairs; returns the running point count."""
    total += len(pts)
    if total > MAX_POINTS:
        raise SourceError(f"{label}: more than {MAX_POINTS} points in all; simplify the input")
    for j, p in enumerate(pts):
        if not (isinstance(p, list) and len(p) == 2):
            raise SourceError(f"{where}, point {j}: expected [x, y], got {preview(p)}")
        number(p[0], f"{where}, point {j}: x")
        number(p[1], f"{where}, point {j}: y")
    return total


def preview(value) -> str:
    """The start of a JSON value, for messages (strings, lists, objects cut at 40 characters)."""
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= 40 else text[:37] + "..."
