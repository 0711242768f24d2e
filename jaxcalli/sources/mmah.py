"""Make Me a Hanzi: ``graphics.txt`` JSON lines or hanzi-writer JSON; the medians are the strokes.

Each stroke's ``strokes`` entry is its outline (an SVG path in the medians' frame); a median
point's width is the diameter of the largest circle centred on it inside the outline: twice its
distance to the outline, 0 where the point lies outside.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import SourceError
from ..limits import MAX_COORDINATE, MAX_OUTLINE_WORK
from ..strokes import Character, Frame, Stroke, make_character
from .reader import check_pairs, open_source, parse_json, reraise

__all__ = ["MMAH_FRAME", "OUTLINE_TOLERANCE", "MAX_OUTLINE_WORK", "load_mmah", "outline_widths"]

#: The 1024-unit Make Me a Hanzi frame, y up (x 0..1024, y -124..900).
MMAH_FRAME = Frame(width=1024.0, height=1024.0, y_down=False, x0=0.0, y0=-124.0)
#: Chord error of the sampled outlines, frame units (0.5 of 1024: half a millimetre on a 1 m box).
OUTLINE_TOLERANCE = 0.5
_CHUNK = 2**18  # pairs measured at once (2 MiB a float64 array)


def _rings(outline, where: str, tol: float, budget) -> list[np.ndarray]:
    """The closed rings of one outline (an SVG path string), each ``(R, 2)``, sampled to ``tol``."""
    import svgelements as se

    from .svg import sample_shape

    if not isinstance(outline, str):
        raise SourceError(f"{where}: outline must be an SVG path string")
    try:
        path = se.Path(outline)
        rings = sample_shape(path, tol, where, budget)
    except ValueError:
        raise SourceError(f"{where}: outline is not readable SVG path data ({outline[:40]!r})") from None
    out = []
    for ring in rings:
        if not (np.abs(ring) <= MAX_COORDINATE).all():  # NaN fails too
            raise SourceError(f"{where}: outline has coordinates that are not finite or exceed {MAX_COORDINATE:g}")
        if ring.shape[0] >= 2:
            out.append(ring if np.array_equal(ring[0], ring[-1]) else np.vstack([ring, ring[:1]]))
    return out


def outline_widths(points: np.ndarray, rings: list[np.ndarray]) -> np.ndarray:
    """Twice the distance of each of ``points`` ``(K, 2)`` to the outline ``rings``; 0 outside them.

    Inside is the even-odd rule over all rings (a ring inside another is a hole).
    """
    points = np.asarray(points, dtype=np.float64)
    if not rings:
        return np.zeros(points.shape[0])
    a = np.concatenate([r[:-1] for r in rings])
    b = np.concatenate([r[1:] for r in rings])
    d = b - a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), np.finfo(float).tiny)
    dist = np.empty(points.shape[0])
    inside = np.empty(points.shape[0], dtype=bool)
    step = max(1, _CHUNK // a.shape[0])
    for k in range(0, points.shape[0], step):
        p = points[k : k + step, None, :]
        s = np.clip(np.einsum("kij,ij->ki", p - a, d) / dd, 0.0, 1.0)
        dist[k : k + step] = np.min(np.hypot(*np.moveaxis(a + s[..., None] * d - p, -1, 0)), axis=1)
        py, px = p[..., 1], p[..., 0]
        straddle = (a[:, 1] > py) != (b[:, 1] > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[:, 0] + (py - a[:, 1]) * d[:, 0] / d[:, 1]
        inside[k : k + step] = np.count_nonzero(straddle & (px < x_cross), axis=1) % 2 == 1
    return np.where(inside, 2.0 * dist, 0.0)


def _widths(doc: dict, medians: list, where: str, work: list[int]) -> list[np.ndarray | None]:
    """One width array per median from the ``strokes`` outlines, or ``None`` each without them."""
    outlines = doc.get("strokes")
    if outlines is None or outlines == []:
        return [None] * len(medians)
    if not isinstance(outlines, list) or len(outlines) != len(medians):
        n = len(outlines) if isinstance(outlines, list) else "no list of"
        raise SourceError(f'{where}: "strokes" has {n} outlines for {len(medians)} medians; give one outline per median')
    from .svg import SampleBudget

    out: list[np.ndarray | None] = []
    budget = SampleBudget()
    for i, (outline, m) in enumerate(zip(outlines, medians)):
        rings = _rings(outline, f"{where}: stroke {i}", OUTLINE_TOLERANCE, budget)
        work[0] += len(m) * sum(r.shape[0] - 1 for r in rings)
        if work[0] > MAX_OUTLINE_WORK:
            raise SourceError(
                f"{where}: the outlines are too detailed for their medians (more than "
                f"{MAX_OUTLINE_WORK:.0e} point-segment distances); simplify them"
            )
        out.append(outline_widths(m, rings))
    return out


def _character(doc, where: str, label: str, default_name: str, total: int, work: list[int]) -> tuple[Character, int]:
    if not isinstance(doc, dict) or "medians" not in doc:
        raise SourceError(f'{where}: expected an object with "medians" (Make Me a Hanzi format)')
    med = doc["medians"]
    if not isinstance(med, list):
        raise SourceError(f'{where}: "medians" must be a list of polylines')
    for i, m in enumerate(med):
        if not isinstance(m, list):
            raise SourceError(f"{where}: median {i} must be a list of [x, y] pairs")
        total = check_pairs(m, f"{where}: stroke {i}", label, total)
    nm = doc.get("character", default_name)
    if not isinstance(nm, str):
        raise SourceError(f'{where}: "character" must be a string')
    plain = make_character(nm, [Stroke(m) for m in med], MMAH_FRAME, source=where)  # points checked first
    widths = _widths(doc, [s.points for s in plain.strokes], where, work)
    return plain._replace(strokes=tuple(s._replace(width=w) for s, w in zip(plain.strokes, widths))), total


@reraise
def load_mmah(source: bytes | str | os.PathLike, *, name: str = "", label: str = "") -> list[Character]:
    """Characters of a Make Me a Hanzi ``graphics.txt`` (JSON lines) or hanzi-writer JSON file."""
    source, name, label = open_source(source, name, label, "Make Me a Hanzi")
    docs = parse_json(source, label)
    out = []
    total = 0
    work = [0]
    for k, doc in enumerate(docs):
        where = label if len(docs) == 1 else f"{label}: line {k + 1}"
        ch, total = _character(doc, where, label, name if len(docs) == 1 else f"{name}-{k + 1}", total, work)
        out.append(ch)
    if not out:
        raise SourceError(f"{label}: no characters found")
    return out
