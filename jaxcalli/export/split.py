"""``--split-strokes``: one part per brush-down stroke, cut where the UAV (nearly) hovers in between.

Between two contact intervals the brush lifts, crosses at the lift height and hovers above the
next stroke before it descends; each cut is at the slowest moment of that pen-up gap (sampled 32
times per span), so a part starts and ends close to rest, in the air. Part ``k`` holds the
descent onto stroke ``k``, the stroke, the lift and the crossing towards stroke ``k + 1``; the
first part starts at 0 and the last ends at the trajectory's end.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .pieces import Pieces, contact_intervals, evaluate_pieces

__all__ = ["stroke_windows"]

_SAMPLES = 32  # per span


def stroke_windows(reference: Pieces, board_z: float) -> list[tuple[float, float]]:
    """``[(t0, t1), ...]``, one window a contact interval, covering ``[0, duration]`` without gaps (s)."""
    contact = contact_intervals(reference, board_z)
    if not contact:
        raise InputError("--split-strokes: the trajectory never touches the board, so it has no strokes to split")
    cuts = [0.0]
    starts = reference.starts
    for (_, up), (down, _) in zip(contact[:-1], contact[1:]):
        first = np.searchsorted(starts, up)
        last = np.searchsorted(starts, down)
        t = np.linspace(up, down, max(8, _SAMPLES * int(last - first + 1)))[1:-1]
        speed = np.linalg.norm(evaluate_pieces(reference, t, 1), axis=1)
        cut = float(t[np.argmin(speed)])
        nearest = starts[np.argmin(np.abs(starts - cut))]
        cuts.append(float(nearest) if abs(nearest - cut) < 1e-9 else cut)  # no sliver pieces
    cuts.append(reference.duration)
    return list(zip(cuts[:-1], cuts[1:]))
