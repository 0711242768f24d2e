"""Intended and flown ink width: what the plan asks of the brush and what the flight laid down.

The plan records the intended width as the press: the brush-tip height of its pen-down waypoints
(the trajectory file's ``problem.waypoints``, see :mod:`jaxcalli.path.press`), which the brush
model turns into a footprint width. Two uses here:

* :func:`intended_stroke_widths`: the reference ink's width along every input stroke, each stroke
  point taking the intended width of the nearest pen-down waypoint; ``None`` when the plan presses
  every waypoint equally (or records no waypoints): the reference is then drawn at the nominal
  width, as before the width profiles.
* :func:`width_report`: per stroke (each run of planned contact), the flown width against the
  intended one at the same instants: the intended width of the planned tip height, the flown
  footprint of the simulated brush, over the samples where the plan presses at least
  :data:`WRITING_DESCENT` (the touchdown and the lift are left out); correlation along the stroke
  and mean error (mm).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .brush import footprint_width, normal_force
from .params import BrushParams

__all__ = ["WRITING_DESCENT", "intended_stroke_widths", "width_report"]

WRITING_DESCENT = 0.003  # m, planned descent from which a sample counts as writing (the press starts at 4 mm)
_FLAT = 1e-4  # m, a stroke whose intended width varies less (std) has no correlation to report


def _width(descent, brush: BrushParams) -> np.ndarray:
    return np.asarray(footprint_width(normal_force(np.asarray(descent, dtype=float), brush), brush), dtype=float)


def intended_stroke_widths(problem: dict | None, board_z: float, strokes: Sequence[np.ndarray], brush: BrushParams):
    """Intended width (m) at every point of every stroke (a list of ``(K_i,)``), or ``None`` when the
    plan's pen-down waypoints are all pressed to one depth (or ``problem`` has no waypoints)."""
    if not problem or not isinstance(problem.get("waypoints"), dict):
        return None
    wp: dict = problem["waypoints"]
    try:
        p = np.asarray(wp["p"], dtype=np.float64)
        down = np.asarray(wp["pen_down"], dtype=np.bool_)
    except (KeyError, TypeError, ValueError):
        return None
    if p.ndim != 2 or p.shape[1] != 3 or down.shape != p.shape[:1] or not down.any() or not strokes:
        return None
    # the writing waypoints: pressed at least WRITING_DESCENT, and of a vertical leg (one xy) the deepest
    depth = float(board_z) - p[down, 2]
    xy = p[down, :2]
    keep = depth >= WRITING_DESCENT
    if not keep.any():
        return None
    depth, xy = depth[keep], xy[keep]
    order = np.argsort(-depth, kind="stable")
    _, first = np.unique(np.round(xy[order], 9), axis=0, return_index=True)
    depth, xy = depth[order][first], xy[order][first]
    if np.ptp(depth) <= 1e-9:
        return None
    width = _width(depth, brush)
    tree = cKDTree(xy)
    return [width[tree.query(np.asarray(s, dtype=float).reshape(-1, 2))[1]] for s in strokes]


def _runs(flag: np.ndarray) -> list[np.ndarray]:
    idx = np.flatnonzero(flag)
    if idx.size == 0:
        return []
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)


def width_report(tip_ref_z: np.ndarray, planned: np.ndarray, flown_width: np.ndarray, brush: BrushParams) -> dict:
    """Flown width against intended, per stroke (each run of ``planned`` contact).

    ``tip_ref_z`` (K,) planned tip height with the board at 0 (m), ``planned`` (K,) planned
    contact, ``flown_width`` (K,) the simulated footprint (m). Returns ``{"strokes": [...],
    "mean_abs_error_mm": ..., "min_correlation": ...}``; each stroke has its sample count, intended
    and flown mean, min and max width (mm), the mean error (flown - intended) and mean absolute
    error (mm), and the correlation along it (``None`` where the intended width is flat).
    """
    descent = -np.asarray(tip_ref_z, dtype=float)
    writing = np.asarray(planned, dtype=bool) & (descent >= WRITING_DESCENT)
    intended = _width(descent, brush)
    flown = np.asarray(flown_width, dtype=float)
    rows, errors, corrs = [], [], []
    for run in _runs(writing):
        a, b = intended[run], flown[run]
        corr = None
        if run.size > 2 and np.std(a) > _FLAT and np.std(b) > 0:
            corr = float(np.corrcoef(a, b)[0, 1])
            corrs.append(corr)
        errors.append(b - a)
        rows.append(
            {
                "samples": int(run.size),
                "intended_mm": [1e3 * float(f(a)) for f in (np.mean, np.min, np.max)],
                "flown_mm": [1e3 * float(f(b)) for f in (np.mean, np.min, np.max)],
                "mean_error_mm": 1e3 * float(np.mean(b - a)),
                "mean_abs_error_mm": 1e3 * float(np.mean(np.abs(b - a))),
                "correlation": corr,
            }
        )
    allerr = np.concatenate(errors) if errors else np.zeros(0)
    return {
        "strokes": rows,
        "mean_abs_error_mm": 1e3 * float(np.mean(np.abs(allerr))) if allerr.size else float("nan"),
        "mean_error_mm": 1e3 * float(np.mean(allerr)) if allerr.size else float("nan"),
        "min_correlation": min(corrs) if corrs else None,
    }
