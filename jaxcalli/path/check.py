"""The pen-up guarantee, checked on a planned trajectory by dense sampling.

:func:`check_plan` verifies that the brush touches the board exactly once per stroke, in order,
only near that stroke, and is at least ``clearance`` above the board during every transit.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .._checks import check_like, check_positive, check_type
from ..strokes import Character
from ..turning import polyline_distance
from .legs import Waypoints
from .options import PathOptions

__all__ = ["PlanCheck", "check_plan"]


class PlanCheck(NamedTuple):
    """What :func:`check_plan` measured on a planned trajectory (m, s).

    Attributes:
        ok: every requirement below holds.
        contacts: number of intervals with the brush on the board (should equal the strokes).
        strokes: number of strokes.
        ink_error: largest distance of a pen-down sample to the stroke it belongs to, m.
        ink_error_per_stroke: ``(S,)`` the same per stroke (inf where a stroke has no contact).
        min_transit_height: lowest tip height above the board between strokes, m.
        messages: what failed, one line each.
    """

    ok: bool
    contacts: int
    strokes: int
    ink_error: float
    ink_error_per_stroke: np.ndarray
    min_transit_height: float
    messages: tuple[str, ...]


def check_plan(
    trajectory: Any, board: Character, wp: Waypoints, options: PathOptions = PathOptions(), *, step: float = 2e-3
) -> PlanCheck:
    """Verify the pen-up guarantee on the planned ``trajectory`` by sampling every ``step`` seconds.

    Requirements: one contact interval per stroke, in order, each starting after the waypoint
    above the stroke and ending before the waypoint above its end; every pen-down sample within
    ``options.ink_tolerance`` of its input stroke; the tip at least ``options.clearance`` above
    the board from the moment it is above one stroke's end until it is above the next stroke.

    ``trajectory`` needs ``duration``, ``position(t)`` and ``board_z`` (a
    :class:`jaxcalli.trajectory.Trajectory`).
    """
    check_like(trajectory, ("duration", "position", "board_z"), "trajectory", "Trajectory")
    check_type(board, Character, "board"), check_type(wp, Waypoints, "wp")
    o, step = check_type(options, PathOptions, "options"), check_positive(step, "step", "seconds")
    T = float(trajectory.duration)
    t = np.linspace(0.0, T, max(int(np.ceil(T / step)), 2) + 1)
    p = np.asarray(trajectory.position(t))
    h = p[:, 2] - float(trajectory.board_z)
    down = h <= 0.0
    # Contact intervals on the samples.
    edges = np.diff(down.astype(np.int8))
    starts = [int(i) for i in np.flatnonzero(edges == 1) + 1]
    ends = [int(i) for i in np.flatnonzero(edges == -1)]
    if down[0]:
        starts.insert(0, 0)
    if down[-1]:
        ends.append(down.shape[0] - 1)
    intervals = list(zip(starts, ends))
    S = len(board.strokes)
    msgs = []
    if len(intervals) != S:
        msgs.append(f"the brush touches the board {len(intervals)} times for {S} strokes")
    per = np.full(S, np.inf)
    win = wp.windows
    for a, b in intervals:
        tm = 0.5 * (t[a] + t[b])
        k = int(np.searchsorted(win[:, 0], tm, side="right")) - 1
        if k < 0 or not (win[k, 0] <= t[a] and t[b] <= win[k, 3]):
            msgs.append(f"contact from {t[a]:.3f} s to {t[b]:.3f} s lies outside every stroke's window")
            continue
        d = polyline_distance(p[a : b + 1, :2], board.strokes[k].points)
        per[k] = d.max() if per[k] == np.inf else max(per[k], d.max())
    ink = float(per.max()) if S else 0.0
    if np.isfinite(ink) and ink > o.ink_tolerance:
        k = int(np.argmax(per))
        msgs.append(
            f"stroke {k}: the pen-down path strays {ink * 1e3:.1f} mm from the input (tolerance {o.ink_tolerance * 1e3:.1f} mm)"
        )
    low = np.inf
    if S > 1:  # the samples from above stroke k's end to above stroke k + 1: a slice each (t is sorted)
        first = np.searchsorted(t, win[: S - 1, 3], side="left")
        stop = np.searchsorted(t, win[1:S, 0], side="right")
        low = min([low] + [float(h[a:b].min()) for a, b in zip(first.tolist(), stop.tolist()) if b > a])
    if low < o.clearance:
        msgs.append(
            f"the brush comes within {low * 1e3:.1f} mm of the board between strokes (clearance {o.clearance * 1e3:.0f} mm)"
        )
    return PlanCheck(
        ok=not msgs,
        contacts=len(intervals),
        strokes=S,
        ink_error=ink,
        ink_error_per_stroke=per,
        min_transit_height=float(low),
        messages=tuple(msgs),
    )
