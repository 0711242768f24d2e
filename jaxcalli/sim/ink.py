"""Board rendering: ink from the brush tip's path while in contact, as a boolean raster.

The board is a grid of square pixels (``px_per_mm`` per millimetre, 1 or finer), row 0 at the
*top* of the board (largest y), so the array is an image the right way up. A path is a sequence of
footprint centres (x, y) with widths; consecutive samples that are both inked are joined by
densifying the segment to half-pixel spacing with linearly interpolated width, and the ink is the
union of the discs (a swept, variable-width stroke). Each pixel is inked when its distance to the
nearest footprint centre is at most that centre's half-width. The nearest centre is found by a
Euclidean distance transform of the pixels holding centres, and the distance is then measured to
that centre's exact (sub-pixel) position; the nearest centre's width stands in for the widest
covering disc, which is exact for constant width and off by less than a pixel where the width
varies slowly along the path.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from ..errors import InputError

__all__ = ["BoardGrid", "board_grid", "render_path", "render_polylines", "distance_to_polylines_m"]


class BoardGrid(NamedTuple):
    """Raster of the board: lower-left corner (m), pixel size (m) and shape (rows, columns)."""

    x0: float
    y0: float
    pixel: float
    rows: int
    cols: int

    def extent(self) -> tuple[float, float, float, float]:
        """``(left, right, bottom, top)`` in metres, for ``imshow(..., extent=...)``."""
        return (self.x0, self.x0 + self.cols * self.pixel, self.y0, self.y0 + self.rows * self.pixel)

    @property
    def pixel_area_mm2(self) -> float:
        return (self.pixel * 1e3) ** 2


def board_grid(points: Sequence[np.ndarray], px_per_mm: float = 1.0, margin: float = 0.05) -> BoardGrid:
    """The smallest grid holding every (n, 2) array of ``points`` plus ``margin`` metres around."""
    if not px_per_mm >= 1.0:
        raise InputError(f"px_per_mm must be at least 1 (the board is rendered at 1 px/mm or finer), got {px_per_mm}")
    pts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in points if np.size(p)]
    if not pts:
        raise InputError("board_grid needs at least one point to size the board")
    allp = np.concatenate(pts)
    lo = allp.min(axis=0) - margin
    hi = allp.max(axis=0) + margin
    pixel = 1e-3 / px_per_mm
    cols, rows = (int(np.ceil(v)) for v in (hi - lo) / pixel)
    return BoardGrid(float(lo[0]), float(lo[1]), pixel, max(rows, 1), max(cols, 1))


def _densify(xy: np.ndarray, w: np.ndarray, join: np.ndarray, pixel: float):
    """Insert points on each joined segment so consecutive centres are at most half a pixel apart."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    n_sub = np.where(join, np.ceil(seg / (0.5 * pixel)).astype(int), 0)
    out_xy, out_w = [xy], [w]
    for i in np.nonzero(n_sub > 1)[0]:
        s = np.arange(1, n_sub[i])[:, None] / n_sub[i]
        out_xy.append(xy[i] + s * (xy[i + 1] - xy[i]))
        out_w.append(w[i] + s[:, 0] * (w[i + 1] - w[i]))
    return np.concatenate(out_xy), np.concatenate(out_w)


def _to_pixels(xy: np.ndarray, grid: BoardGrid):
    col = np.floor((xy[:, 0] - grid.x0) / grid.pixel).astype(int)
    row = grid.rows - 1 - np.floor((xy[:, 1] - grid.y0) / grid.pixel).astype(int)
    keep = (row >= 0) & (row < grid.rows) & (col >= 0) & (col < grid.cols)
    return row, col, keep


def _window(row: np.ndarray, col: np.ndarray, radius_px: float, grid: BoardGrid) -> tuple[slice, slice]:
    """Rows and columns that a disc of ``radius_px`` pixels centred in the pixels ``(row, col)``
    can reach: a pixel centre farther than the radius plus one pixel from every centre pixel
    is never inked."""
    pad = int(np.ceil(radius_px)) + 2
    rows = slice(max(int(row.min()) - pad, 0), min(int(row.max()) + pad + 1, grid.rows))
    cols = slice(max(int(col.min()) - pad, 0), min(int(col.max()) + pad + 1, grid.cols))
    return rows, cols


def _splat(xy: np.ndarray, w: np.ndarray, grid: BoardGrid) -> np.ndarray:
    """Union of discs of diameter ``w`` (m) centred at ``xy`` (m), on ``grid``.

    The work (and memory) is that of the window the discs can reach (:func:`_window`), not of the
    whole board, so a short stroke on a large board is cheap.
    """
    ink = np.zeros((grid.rows, grid.cols), dtype=bool)
    keep = w > 0
    if not np.any(keep):
        return ink
    row, col, inside = _to_pixels(xy[keep], grid)
    w = w[keep][inside]
    row, col = row[inside], col[inside]
    if row.size == 0:
        return ink
    rs, cs = _window(row, col, 0.5 * float(w.max()) / grid.pixel, grid)
    shape = (rs.stop - rs.start, cs.stop - cs.start)
    r, c = row - rs.start, col - cs.start
    # per centre pixel: the widest footprint that falls in it and that footprint's exact position
    order = np.argsort(w, kind="stable")
    radius_px = np.zeros(shape)
    cx = np.zeros(shape)
    cy = np.zeros(shape)
    radius_px[r[order], c[order]] = 0.5 * w[order] / grid.pixel
    cx[r[order], c[order]] = (xy[keep][inside][order, 0] - grid.x0) / grid.pixel
    cy[r[order], c[order]] = (xy[keep][inside][order, 1] - grid.y0) / grid.pixel
    centres = np.zeros(shape, dtype=bool)
    centres[r, c] = True
    _, (ir, ic) = ndimage.distance_transform_edt(~centres, return_indices=True)
    # exact distance from each pixel centre to the nearest centre pixel's footprint position
    px = np.arange(cs.start, cs.stop)[None, :] + 0.5
    py = (grid.rows - 1 - np.arange(rs.start, rs.stop))[:, None] + 0.5
    dist = np.hypot(px - cx[ir, ic], py - cy[ir, ic])
    ink[rs, cs] = dist <= radius_px[ir, ic]
    return ink


def render_path(xy, width, grid: BoardGrid) -> np.ndarray:
    """Ink of a sampled path: ``xy`` (K, 2) centres (m), ``width`` (K,) footprint widths (m, 0 = lifted)."""
    xy = np.asarray(xy, dtype=float)
    w = np.asarray(width, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2 or w.shape != xy.shape[:1]:
        raise InputError(f"render_path needs xy (K, 2) and width (K,), got {xy.shape} and {w.shape}")
    if xy.shape[0] > 1:
        join = (w[:-1] > 0) & (w[1:] > 0)
        xy, w = _densify(xy, w, join, grid.pixel)
    return _splat(xy, w, grid)


def render_polylines(polylines: Sequence[np.ndarray], width: float, grid: BoardGrid) -> np.ndarray:
    """Ink of strokes drawn with a constant footprint ``width`` (m): each (n, 2) polyline in metres."""
    ink = np.zeros((grid.rows, grid.cols), dtype=bool)
    for line in polylines:
        line = np.asarray(line, dtype=float).reshape(-1, 2)
        if line.shape[0]:
            ink |= render_path(line, np.full(line.shape[0], float(width)), grid)
    return ink


def distance_to_polylines_m(polylines: Sequence[np.ndarray], grid: BoardGrid) -> np.ndarray:
    """Distance (m) of every pixel centre to the nearest point of any polyline.

    Each polyline is densified to a quarter-pixel spacing ``s`` and the distance is that to the
    nearest densified point (a k-d tree query), which exceeds the true distance to the polyline by
    at most ``s / 2``, an eighth of a pixel. A one-point polyline (a dot) is its point.
    """
    pts = []
    for line in polylines:
        line = np.asarray(line, dtype=float).reshape(-1, 2)
        if line.shape[0] == 0:
            continue
        pts.append(line[:1])
        for a, b in zip(line[:-1], line[1:]):
            n = max(int(np.ceil(np.linalg.norm(b - a) / (0.25 * grid.pixel))), 1)
            pts.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    if not pts:
        return np.full((grid.rows, grid.cols), np.inf)
    x = grid.x0 + (np.arange(grid.cols) + 0.5) * grid.pixel
    y = grid.y0 + (grid.rows - 1 - np.arange(grid.rows) + 0.5) * grid.pixel
    xx, yy = np.meshgrid(x, y)
    dist, _ = cKDTree(np.concatenate(pts)).query(np.stack([xx.ravel(), yy.ravel()], axis=1))
    return dist.reshape(grid.rows, grid.cols)
