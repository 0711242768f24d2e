"""Turning points by split-and-merge (paper sec. 4; Borges & Aldon 2000).

Run on board coordinates (metres), so the threshold is physical: every input point of a stroke
lies within ``threshold`` of the polyline through its turning points. The distance used is the
distance to the *segment* (not to the infinite line through it), which is what that guarantee
needs, and which also gives the degenerate cases a meaning:

- a closed loop (first point == last point): the chord is a point; the split takes the point
  farthest from it, and the loop comes out as at least two segments;
- repeated consecutive points: they are equivalent to one point and never become two turning
  points at the same place (the first index of a run is kept);
- a dot (one point, or all points equal): one turning point, index 0; a short dab whose points
  all lie within ``threshold`` of its ends keeps its two endpoints.

Split: recursively split ``A..B`` at the point farthest from segment ``AB`` while that distance
exceeds the threshold. Merge: repeatedly drop an interior turning point when the segment joining
its neighbours still holds every point between them within the threshold. Endpoints and the
chronological order are always kept.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._numbers import as_float_array
from .errors import InputError
from .limits import MAX_TURNING_POINTS

__all__ = ["segment_distance", "polyline_distance", "split_and_merge", "DEFAULT_THRESHOLD"]

#: Default threshold on the board, metres (2 mm: a tenth of a brush stroke's width).
DEFAULT_THRESHOLD = 2e-3


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of the points ``p`` ``(K, 2)`` to the segment ``a-b`` (a point when ``a == b``)."""
    ab = b - a
    den = float(ab @ ab)
    ap = p - a
    if den == 0.0:
        return np.hypot(ap[:, 0], ap[:, 1])
    s = np.clip(ap @ ab / den, 0.0, 1.0)
    d = ap - s[:, None] * ab
    return np.hypot(d[:, 0], d[:, 1])


def polyline_distance(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point of ``p`` ``(K, 2)`` to the polyline ``poly`` ``(M, 2)``, ``M >= 1``.

    Long polylines (a 500,000-point tablet stroke) measure only the segments that can be nearest
    (:func:`_nearby_segments`), so the work grows with the points, not points times segments.
    """
    p = np.asarray(p, dtype=np.float64)
    poly = np.asarray(poly, dtype=np.float64)
    if poly.shape[0] == 1:
        return segment_distance(p, poly[0], poly[0])
    if poly.shape[0] > _LONG_POLYLINE:
        return _nearby_segments(p, poly)
    return _every_segment(p, poly)


_LONG_POLYLINE = 512  # vertices; shorter polylines measure every segment
_PAIRS = 2**22  # (point, segment) pairs measured at once
_GROUP = 32  # consecutive points that share one list of candidate segments in :func:`_every_segment`


def _segment_table(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(a, ab, 1 / |ab|^2)`` of the segments of ``poly`` ``(M, 2)`` (0 for a zero-length one)."""
    a, ab = poly[:-1], np.diff(poly, axis=0)
    den = np.einsum("ij,ij->i", ab, ab)
    return a, ab, np.where(den > 0, 1.0 / np.where(den > 0, den, 1.0), 0.0)


def _to_segments(q: np.ndarray, a: np.ndarray, ab: np.ndarray, inv: np.ndarray) -> np.ndarray:
    """Distances ``(..., J)`` of the points ``q`` ``(..., 2)`` to the segments ``(J, 2)`` (or, with
    a leading axis matching ``q``'s, to one segment each): :func:`segment_distance`'s formula."""
    ap0, ap1 = q[..., 0] - a[..., 0], q[..., 1] - a[..., 1]
    s = np.clip((ap0 * ab[..., 0] + ap1 * ab[..., 1]) * inv, 0.0, 1.0)
    return np.hypot(ap0 - s * ab[..., 0], ap1 - s * ab[..., 1])


def _every_segment(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """:func:`polyline_distance` for ``poly`` ``(M, 2)``, ``M >= 2``, exactly, without measuring
    every (point, segment) pair: the points go in groups of :data:`_GROUP` consecutive ones (a
    brush path moves little between samples), each group inside a circle of centre ``c`` and radius
    ``r``. Distance to a set is 1-Lipschitz, so a segment ``j`` with ``d(c, j) - r`` above
    ``min_j d(c, j) + r`` is farther from every point of the group than the nearest segment of
    ``c``, and is not measured; the others are, by :func:`segment_distance`'s formula."""
    a, ab, inv = _segment_table(poly)
    K, G = p.shape[0], _GROUP
    n = -(-K // G)
    groups = np.concatenate([p, np.repeat(p[-1:], n * G - K, axis=0)]).reshape(n, G, 2)
    c = 0.5 * (groups.max(axis=1) + groups.min(axis=1))  # (n, 2)
    r = np.hypot(groups[..., 0] - c[:, None, 0], groups[..., 1] - c[:, None, 1]).max(axis=1)
    dc = _to_segments(c[:, None, :], a, ab, inv)  # (n, M - 1)
    reach = dc.min(axis=1) + r
    keep = dc - r[:, None] <= reach[:, None] * (1 + 1e-9) + 1e-15  # slack for rounding
    out = np.empty((n, G))
    step = max(1, _PAIRS // (G * a.shape[0]))
    for g0 in range(0, n, step):
        b, j = np.nonzero(keep[g0 : g0 + step])  # sorted by group; every group keeps its nearest
        d = _to_segments(groups[g0 + b], a[j, None], ab[j, None], inv[j, None])  # (pairs, G)
        out[g0 : g0 + step] = np.minimum.reduceat(d, np.flatnonzero(np.r_[True, b[1:] != b[:-1]]), axis=0)
    return out.reshape(-1)[:K]


def _nearby_segments(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """:func:`polyline_distance` for long polylines, exactly: a segment whose end points are both
    farther than ``d + L`` from a point (``d`` its distance to the nearest vertex, ``L`` the
    longest segment) cannot be nearer than that vertex, so only segments at vertices within that
    radius (found with a k-d tree) are measured, in chunks."""
    from scipy.spatial import cKDTree

    tree = cKDTree(poly)
    d_vertex, _ = tree.query(p)
    longest = float(np.max(np.linalg.norm(np.diff(poly, axis=0), axis=1)))
    out = d_vertex.copy()
    a, ab, inv = _segment_table(poly)
    last = poly.shape[0] - 2
    for k0 in range(0, p.shape[0], 1024):
        near = tree.query_ball_point(p[k0 : k0 + 1024], d_vertex[k0 : k0 + 1024] + longest)
        pts = np.repeat(np.arange(k0, k0 + len(near)), [2 * len(v) for v in near])
        seg = np.concatenate([np.concatenate([np.asarray(v) - 1, np.asarray(v)]) for v in near])
        ok = (seg >= 0) & (seg <= last)
        pts, seg = pts[ok], seg[ok]
        for c in range(0, pts.size, _PAIRS):
            q, i = pts[c : c + _PAIRS], seg[c : c + _PAIRS]
            np.minimum.at(out, q, _to_segments(p[q], a[i], ab[i], inv[i]))
    return out


def _fits(pts: np.ndarray, i: int, j: int, threshold: float) -> tuple[bool, int]:
    """Whether ``pts[i..j]`` lie within ``threshold`` of segment ``i-j``, and the farthest interior index."""
    if j - i < 2:
        return True, i
    d = segment_distance(pts[i + 1 : j], pts[i], pts[j])
    k = int(np.argmax(d))
    return bool(d[k] <= threshold), i + 1 + k


def split_and_merge(points: ArrayLike, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """Indices (sorted, ``int``) of the turning points of one stroke.

    Args:
        points: ``(K, 2)`` stroke points in board metres, chronological, ``K >= 1``.
        threshold: largest distance (metres) of any input point to the output polyline; > 0.

    Returns:
        Indices into ``points``: starts with 0, ends with ``K - 1``, strictly increasing; a
        single ``[0]`` when every point is the same point (a dot).
    """
    pts = as_float_array(points, "points")
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
        raise InputError(f"points must have shape (K, 2) with K >= 1, got {pts.shape}")
    if not np.isfinite(pts).all():
        raise InputError("points must be finite")
    if not (np.isfinite(threshold) and threshold > 0):
        raise InputError(f"threshold must be a positive distance in metres, got {threshold}")
    # Collapse runs of repeated points; work on the distinct points, map indices back at the end.
    if pts.shape[0] > 1:
        step = np.any(pts[1:] != pts[:-1], axis=1)
        keep = np.concatenate([[True], step])
        idx = np.flatnonzero(keep)
    else:
        idx = np.array([0])
    q = pts[idx]
    n = q.shape[0]
    last = pts.shape[0] - 1
    if n == 1:  # a dot: every point is the same point
        return np.array([0])
    # Split.
    breaks = {0, n - 1}
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        ok, k = _fits(q, i, j, threshold)
        if not ok:
            breaks.add(k)
            if len(breaks) > MAX_TURNING_POINTS:
                raise InputError(
                    f"the stroke has more than {MAX_TURNING_POINTS} turning points at a threshold of "
                    f"{threshold * 1e3:g} mm; simplify it or raise the threshold"
                )
            stack.append((i, k))
            stack.append((k, j))
    b = sorted(breaks)
    # Merge: drop interior breakpoints whose neighbours' segment still fits.
    changed = True
    while changed and len(b) > 2:
        changed = False
        r = 1
        while r < len(b) - 1:
            if _fits(q, b[r - 1], b[r + 1], threshold)[0]:
                del b[r]
                changed = True
            else:
                r += 1
    out = idx[np.array(b)]
    out[-1] = last
    return out
