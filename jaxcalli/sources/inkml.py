"""W3C InkML: each ``<trace>`` a stroke, channels from ``<traceFormat>``, difference coding decoded."""

from __future__ import annotations

import math
import os
import re

import numpy as np

from ..errors import SourceError
from ..strokes import MAX_POINTS, MAX_STROKES, Character, Stroke, make_character
from .reader import local_name, open_source, parse_xml, reraise

__all__ = ["load_inkml"]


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


@reraise
def load_inkml(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> Character:
    """Strokes of an InkML document (bytes or a file path); see :mod:`jaxcalli.sources`."""
    source, name, label = open_source(source, name, label, "InkML")
    root = parse_xml(source, label, "InkML")
    if local_name(root.tag) != "ink":
        raise SourceError(f"{label}: root element is <{local_name(root.tag)}>, expected <ink>")
    names, units, maxima = ["X", "Y"], {}, {}
    for el in root.iter():
        if local_name(el.tag) == "traceFormat":
            chans = [c for c in el if local_name(c.tag) == "channel"]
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
    traces = [el for el in root.iter() if local_name(el.tag) == "trace"]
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
            fmax_text = maxima.get("F")
            try:
                fmax = float(fmax_text) if fmax_text is not None else None
            except ValueError:
                raise SourceError(f"{label}: channel F has max={fmax_text!r}, not a number") from None
            if fmax is None or not fmax > 0:
                fmax = max(1.0, float(np.nanmax(f))) if np.isfinite(f).all() else 1.0
            with np.errstate(all="ignore"):  # a tiny max overflows: make_stroke refuses the pressure
                pr = f / fmax
        strokes.append(Stroke(pts, t, pr))
    if not strokes:
        raise SourceError(f"{label}: no <trace> elements")
    return make_character(name, strokes, None, source=label)
