"""Make Me a Hanzi: ``graphics.txt`` JSON lines or hanzi-writer JSON; the medians are the strokes."""

from __future__ import annotations

import os

from ..errors import SourceError
from ..strokes import Character, Frame, Stroke, make_character
from .reader import check_pairs, open_source, parse_json, reraise

__all__ = ["MMAH_FRAME", "load_mmah"]

#: The 1024-unit Make Me a Hanzi frame, y up (x 0..1024, y -124..900).
MMAH_FRAME = Frame(width=1024.0, height=1024.0, y_down=False, x0=0.0, y0=-124.0)


@reraise
def load_mmah(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> list[Character]:
    """Characters of a Make Me a Hanzi ``graphics.txt`` (JSON lines) or hanzi-writer JSON file."""
    source, name, label = open_source(source, name, label, "Make Me a Hanzi")
    docs = parse_json(source, label)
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
            total = check_pairs(m, f"{where}: stroke {i}", label, total)
            strokes.append(Stroke(m))
        nm = doc.get("character", name if len(docs) == 1 else f"{name}-{k + 1}")
        if not isinstance(nm, str):
            raise SourceError(f"{where}: \"character\" must be a string")
        out.append(make_character(nm, strokes, MMAH_FRAME, source=where))
    if not out:
        raise SourceError(f"{label}: no characters found")
    return out
