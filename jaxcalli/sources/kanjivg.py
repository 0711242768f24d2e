"""Built-in characters: KanjiVG (from the installed ``kanjivg`` distribution), and Make Me a Hanzi
files bundled with jaxcalli (``jaxcalli/data/hanzi/``) for characters KanjiVG lacks."""

from __future__ import annotations

import functools
import importlib.metadata
import re
from pathlib import Path

import numpy as np

from .._checks import check_positive
from ..errors import SourceError
from ..strokes import Character, Stroke
from .mmah import load_mmah
from .reader import read_bytes
from .svg import load_svg

__all__ = ["BUNDLED_HANZI", "builtin_character", "has_builtin", "kanjivg_files"]

#: Make Me a Hanzi files bundled with jaxcalli for characters KanjiVG lacks (see its README.md).
BUNDLED_HANZI = Path(__file__).parent.parent / "data" / "hanzi"


@functools.lru_cache(maxsize=1)
def kanjivg_files() -> dict[str, Path]:
    """Map of code point (5 hex digits) to the plain KanjiVG SVG, from the installed distribution."""
    try:
        dist = importlib.metadata.distribution("kanjivg")
    except importlib.metadata.PackageNotFoundError:
        return {}
    out = {}
    for f in dist.files or ():
        parts = f.parts
        if len(parts) >= 2 and parts[-2] == "kanji" and re.fullmatch(r"[0-9a-f]{5}\.svg", parts[-1]):
            out[parts[-1][:5]] = Path(str(dist.locate_file(f)))
    return out


def _bundled_file(char: str) -> Path | None:
    f = BUNDLED_HANZI / f"{ord(char):05x}.json"
    return f if f.is_file() else None


def has_builtin(char: str) -> bool:
    """Whether ``char`` (one character) is built in (KanjiVG, or a bundled Make Me a Hanzi file)."""
    return len(char) == 1 and (f"{ord(char):05x}" in kanjivg_files() or _bundled_file(char) is not None)


def builtin_character(char: str, *, box: float = 1.0, chord_error: float = 0.5e-3) -> Character:
    """The built-in strokes of ``char`` (one character).

    From KanjiVG (109-unit frame, y down) when it has the character, else from a Make Me a Hanzi
    file bundled with jaxcalli (:data:`BUNDLED_HANZI`, e.g. the simplified 马; 1024-unit frame,
    y up). Each file is parsed once per ``box`` and ``chord_error`` in a process (the last
    :data:`PARSED_CACHE` kept); every call returns its own copy of the arrays.
    """
    if not isinstance(char, str) or len(char) != 1:
        raise SourceError(f"built-in characters are looked up one at a time, got {char!r}")
    files = kanjivg_files()
    bundled = _bundled_file(char)
    if f"{ord(char):05x}" not in files and bundled is not None:
        return _copy(_parsed(bundled, char))
    if not files:
        raise SourceError("the kanjivg package is not installed (pip install kanjivg); give a file with `jaxcalli plan FILE`")
    f = files.get(f"{ord(char):05x}")
    if f is None:
        raise SourceError(
            f"{char!r} (U+{ord(char):04X}) is not among the {len(files)} built-in KanjiVG characters; "
            "give its strokes as a file instead: `jaxcalli plan FILE` with an SVG, jaxcalli JSON, "
            "InkML or Make Me a Hanzi file"
        )
    box, chord_error = check_positive(box, "box", "metres"), check_positive(chord_error, "chord_error", "metres")
    return _copy(_parsed(f, char, box, chord_error))


PARSED_CACHE = 256
"""How many parsed built-in characters :func:`builtin_character` keeps (parsing 光's SVG again
took about 2 ms of a warm plan's host work)."""


@functools.lru_cache(maxsize=PARSED_CACHE)
def _parsed(file: Path, char: str, box: float = 1.0, chord_error: float = 0.5e-3) -> Character:
    """``char`` parsed from ``file``: a bundled Make Me a Hanzi file, or a KanjiVG SVG sampled for
    a ``box``-metre board to ``chord_error`` metres. Shared: :func:`builtin_character` copies it."""
    if file.suffix == ".json":
        return load_mmah(read_bytes(file), name=char, label=f"Make Me a Hanzi {char} (bundled)")[0]
    return load_svg(read_bytes(file), name=char, label=f"KanjiVG {char}", box=box, chord_error=chord_error)


def _copy(character: Character) -> Character:
    """``character`` with every stroke array copied (the caller may change them)."""

    def copied(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a.copy()

    strokes = tuple(Stroke(s.points.copy(), copied(s.t), copied(s.pressure), copied(s.width)) for s in character.strokes)
    return character._replace(strokes=strokes)
