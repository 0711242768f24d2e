"""What every loader shares: reading a file with a size limit, opening a source, JSON parsing,
number checks, and turning validation errors into :class:`~jaxcalli.errors.SourceError`."""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

from ..errors import InputError, SourceError
from ..strokes import MAX_POINTS

__all__ = ["MAX_FILE_BYTES", "MAX_SVG_BYTES", "read_bytes", "open_source", "reraise", "parse_json", "number", "check_pairs"]

#: Largest source file read, in bytes: far above any real character (a KanjiVG file is ~3 kB,
#: a minute of 200 Hz tablet ink ~0.5 MB), far below a 10-million-point file (>= 40 MB).
MAX_FILE_BYTES = 16 * 2**20
#: SVG is parsed in pure Python, so its limit is lower.
MAX_SVG_BYTES = 4 * 2**20


def read_bytes(path: str | os.PathLike, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of ``path``; raises :class:`SourceError` if it is missing, a folder, empty or over ``limit``."""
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


def parse_json(data: bytes, label: str) -> list:
    """The JSON document(s) of ``data``: one document, or one per line for JSON lines files."""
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


def number(v, what: str) -> float:
    """``v`` as a float; raises :class:`SourceError` naming ``what`` unless it is a JSON number."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SourceError(f"{what} must be a number, got {json.dumps(v)[:40]}")
    return float(v)


def check_pairs(pts, where: str, label: str, total: int) -> int:
    """Check a JSON list of ``[x, y]`` number pairs; returns the running point count."""
    total += len(pts)
    if total > MAX_POINTS:
        raise SourceError(f"{label}: more than {MAX_POINTS} points in all; simplify the input")
    for j, p in enumerate(pts):
        if not (isinstance(p, list) and len(p) == 2):
            raise SourceError(f"{where}, point {j}: expected [x, y], got {json.dumps(p)[:40]}")
        number(p[0], f"{where}, point {j}: x")
        number(p[1], f"{where}, point {j}: y")
    return total
