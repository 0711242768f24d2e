"""Turning points to 3-D brush-tip waypoints with pen-up transits and initial times.

For each stroke, in writing order: a waypoint above its first point at the lift height, down to
the writing height (``board_z - depth``, brush pressed on the board; the brush hangs on a free
linear bearing, so commanding the tip below the surface presses it without pushing the airframe),
along the turning points, up at its last point, then across at the lift height to the next
stroke, with intermediate waypoints every ``transit_spacing`` so that the smoothing spline
(it fits the waypoints, it does not interpolate them) stays near the lift height in between.
The trajectory starts above the first stroke and ends above the last one, at rest.

Times come from the input's timestamps where a stroke has them, scaled by one factor per
character so that the mean pen-down speed is ``writing_speed`` (the writer's rhythm is kept);
otherwise from arc length at ``writing_speed``. Vertical moves take ``distance /
vertical_speed`` and transits ``distance / transit_speed``, each at least ``min_move_time``.

:func:`check_plan` verifies the guarantee on a *planned* trajectory by dense sampling: the brush
touches the board exactly once per stroke, in order, only near that stroke, and is at least
``clearance`` above the board during every transit.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .errors import InputError
from .strokes import Character
from .turning import DEFAULT_THRESHOLD, polyline_distance, split_and_merge

__all__ = ["PathOptions", "Waypoints", "PlanCheck", "build_waypoints", "turning_indices", "check_plan"]


class PathOptions(NamedTuple):
    """Physical defaults for the brush path (SI units).

    Sized for the paper's vehicle (about 1 kg, 40 cm motor to motor, tracked by motion capture)
    writing a 1 m character in tens of seconds: 光's six strokes (about 2.4 m of ink on a 1 m
    box) take about 25 s pen-down plus about 20 s of lifts and transits.

    Attributes:
        writing_speed: mean brush speed on the board, m/s.
        transit_speed: horizontal speed between strokes at the lift height, m/s.
        vertical_speed: speed of the lift and the descent, m/s.
        lift_height: brush-tip height above the board during transits, m (a few times the
            vehicle's z tracking error near the pad, where ground effect pushes it).
        press_depth: commanded tip depth below the surface while writing, m, when the input
            has no pressure.
        press_min, press_max: depth at pressure 0 and at pressure 1, m.
        min_move_time: shortest time of one lift, descent or transit leg, s.
        dot_time: time the brush stays down on a dot (a one-point stroke), s.
        settle_time: pause above each stroke before the descent, after pressing down, and
            before lifting, s (the brush stops at the ends of a stroke, as a calligrapher's
            does; without it the spline's momentum smears ink past the stroke ends). 0: none.
        transit_spacing: longest distance between waypoints at the lift height, m.
        stroke_spacing: longest distance between waypoints on the board, m (long straight
            segments between turning points get intermediate waypoints).
        contact_weight: fit weight of the waypoints where the brush goes down and comes up
            (and the ones above them), relative to 1 for the other turning points.
        threshold: split-and-merge threshold on the board, m.
        clearance: smallest tip height above the board accepted during a transit, m.
        ink_tolerance: largest accepted distance of the pen-down path to its input stroke, m.
        board_z: height of the board surface, m.
    """

    writing_speed: float = 0.1
    transit_speed: float = 0.25
    vertical_speed: float = 0.1
    lift_height: float = 0.08
    press_depth: float = 0.01
    press_min: float = 0.004
    press_max: float = 0.02
    min_move_time: float = 0.4
    dot_time: float = 0.4
    settle_time: float = 0.3
    transit_spacing: float = 0.1
    stroke_spacing: float = 0.03
    contact_weight: float = 100.0
    threshold: float = DEFAULT_THRESHOLD
    clearance: float = 0.02
    ink_tolerance: float = 0.008
    board_z: float = 0.0


def check_options(o: PathOptions) -> None:
    """Raise :class:`InputError` naming the first option that is not physical."""
    positive = ("writing_speed", "transit_speed", "vertical_speed", "lift_height", "min_move_time",
                "dot_time", "settle_time", "transit_spacing", "stroke_spacing", "contact_weight", "threshold", "ink_tolerance")
    for name in positive:
        v = getattr(o, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    for name in ("press_depth", "press_min", "press_max", "clearance", "board_z"):
        v = getattr(o, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v)):
            raise InputError(f"{name} must be a finite number, got {v!r}")
    if o.press_depth < 0 or o.press_min < 0 or o.press_max < o.press_min:
        raise InputError(f"need 0 <= press_min <= press_max and press_depth >= 0, got {o.press_min}, {o.press_max}, {o.press_depth}")
    if not 0 <= o.clearance < o.lift_height:
        raise InputError(f"clearance ({o.clearance} m) must be in [0, lift_height = {o.lift_height} m)")


class Waypoints(NamedTuple):
    """Planner input built from a character, plus bookkeeping for checks and plots.

    Attributes:
        points: ``(N, 3)`` brush-tip positions, m.
        times: ``(N,)`` s, ``times[0] == 0``, strictly increasing.
        weights: ``(N,)`` fit weights.
        pen_down: ``(N,)`` bool, True for waypoints with the brush on the board.
        stroke: ``(N,)`` int, the stroke a waypoint belongs to (above, on and lifting from it),
            -1 for intermediate transit waypoints.
        windows: ``(S, 4)`` s, per stroke: times above the first point, down on it, at the last
            point, above the last point.
        turning: per stroke, the ``(M, 2)`` turning points on the board, m.
    """

    points: np.ndarray
    times: np.ndarray
    weights: np.ndarray
    pen_down: np.ndarray
    stroke: np.ndarray
    windows: np.ndarray
    turning: tuple[np.ndarray, ...]


def turning_indices(board: Character, threshold: float = DEFAULT_THRESHOLD) -> list[np.ndarray]:
    """Split-and-merge turning-point indices of every stroke of a character laid out on the board."""
    return [split_and_merge(s.points, threshold) for s in board.strokes]


def _arc(p: np.ndarray) -> np.ndarray:
    if p.shape[0] < 2:
        return np.zeros(p.shape[0])
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])


def build_waypoints(board: Character, options: PathOptions = PathOptions(), indices=None) -> Waypoints:
    """Waypoints, times, weights and pen flags for ``board`` (a character in board metres).

    Args:
        board: the character after :func:`jaxcalli.layout.layout_character`.
        options: see :class:`PathOptions`.
        indices: per stroke turning-point indices; default :func:`turning_indices`.
    """
    check_options(options)
    o = options
    if not board.strokes:
        raise InputError(f"{board.name or 'character'}: no strokes")
    if indices is None:
        indices = turning_indices(board, o.threshold)
    z_lift = o.board_z + o.lift_height
    # One time scale for the strokes that carry timestamps: mean speed = writing_speed.
    t_len, t_dur = 0.0, 0.0
    for s in board.strokes:
        if s.t is not None and s.points.shape[0] > 1:
            t_len += _arc(s.points)[-1]
            t_dur += float(s.t[-1] - s.t[0])
    time_scale = (t_len / o.writing_speed) / t_dur if t_dur > 0 and t_len > 0 else None

    pts, times, wts, down, which = [], [], [], [], []
    windows, turning = [], []
    now = 0.0

    def add(xy, z, dt, w, pen, k):
        nonlocal now
        now += dt
        pts.append((float(xy[0]), float(xy[1]), float(z)))
        times.append(now)
        wts.append(w)
        down.append(pen)
        which.append(k)

    def move_time(dist, speed):
        return max(o.min_move_time, dist / speed)

    def vertical(xy, z0, z1, k):
        # Straight down or up, with waypoints every `stroke_spacing`, all heavy: the xy stays put
        # while the brush is near the board, whatever the transit before or after.
        n = max(1, int(np.ceil(abs(z1 - z0) / o.stroke_spacing)))
        dt = move_time(abs(z1 - z0), o.vertical_speed) / n
        for q in range(1, n + 1):
            z = z0 + (z1 - z0) * q / n
            add(xy, z, dt, o.contact_weight, bool(z <= o.board_z), k)

    prev_xy = None
    for k, (s, idx) in enumerate(zip(board.strokes, indices)):
        idx = np.asarray(idx)
        tp = s.points[idx]
        turning.append(tp)
        if s.pressure is not None:
            depth = o.press_min + s.pressure[idx] * (o.press_max - o.press_min)
        else:
            depth = np.full(idx.shape[0], o.press_depth)
        z_write = o.board_z - depth
        # Across at lift height, with intermediate waypoints.
        if prev_xy is None:
            add(tp[0], z_lift, 0.0, o.contact_weight, False, k)
        else:
            d = float(np.hypot(*(tp[0] - prev_xy)))
            n = max(1, int(np.ceil(d / o.transit_spacing)))
            dt = move_time(d, o.transit_speed) / n
            for j in range(1, n):
                add(prev_xy + (tp[0] - prev_xy) * (j / n), z_lift, dt, 1.0, False, -1)
            add(tp[0], z_lift, dt, o.contact_weight, False, k)
        if o.settle_time > 0:  # hover: the transit's momentum dies out above the stroke
            add(tp[0], z_lift, o.settle_time, o.contact_weight, False, k)
        t_above = now
        vertical(tp[0], z_lift, z_write[0], k)
        t_down = now
        if o.settle_time > 0 and idx.shape[0] > 1:  # press, then move
            add(tp[0], z_write[0], o.settle_time, o.contact_weight, True, k)
        # Along the stroke.
        if idx.shape[0] == 1:
            add(tp[0], z_write[0], o.dot_time, o.contact_weight, True, k)
        else:
            if s.t is not None and time_scale is not None:
                dts = np.diff(s.t[idx]) * time_scale
            else:
                arc = _arc(s.points)[idx]
                dts = np.diff(arc) / o.writing_speed
            # A segment no shorter than its share of the dot time keeps the spline's knots
            # from crowding (input timestamps can be milliseconds apart).
            dts = np.maximum(dts, 1e-3)
            for j in range(1, idx.shape[0]):
                last = j == idx.shape[0] - 1
                # Long segments get intermediate waypoints, so the spline stays on the board
                # and on the line between turning points (it only fits waypoints).
                seg = float(np.hypot(*(tp[j] - tp[j - 1])))
                n = max(1, int(np.ceil(seg / o.stroke_spacing)))
                for q in range(1, n):
                    f = q / n
                    add(tp[j - 1] + f * (tp[j] - tp[j - 1]), (1 - f) * z_write[j - 1] + f * z_write[j],
                        dts[j - 1] / n, 1.0, True, k)
                add(tp[j], z_write[j], dts[j - 1] / n, o.contact_weight if last else 1.0, True, k)
        if o.settle_time > 0 and idx.shape[0] > 1:  # stop, then lift
            add(tp[-1], z_write[-1], o.settle_time, o.contact_weight, True, k)
        t_last = now
        vertical(tp[-1], z_write[-1], z_lift, k)
        windows.append((t_above, t_down, t_last, now))
        if o.settle_time > 0:  # hover: leave the stroke vertically before moving across
            add(tp[-1], z_lift, o.settle_time, o.contact_weight, False, k)
        prev_xy = tp[-1]
    return Waypoints(
        points=np.array(pts, dtype=np.float64),
        times=np.array(times, dtype=np.float64),
        weights=np.array(wts, dtype=np.float64),
        pen_down=np.array(down, dtype=bool),
        stroke=np.array(which, dtype=np.int64),
        windows=np.array(windows, dtype=np.float64),
        turning=tuple(turning),
    )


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


def check_plan(trajectory: Any, board: Character, wp: Waypoints, options: PathOptions = PathOptions(),
               *, step: float = 2e-3) -> PlanCheck:
    """Verify the pen-up guarantee on the planned ``trajectory`` by sampling every ``step`` seconds.

    Requirements: one contact interval per stroke, in order, each starting after the waypoint
    above the stroke and ending before the waypoint above its end; every pen-down sample within
    ``options.ink_tolerance`` of its input stroke; the tip at least ``options.clearance`` above
    the board from the moment it is above one stroke's end until it is above the next stroke.

    ``trajectory`` needs ``duration``, ``position(t)`` and ``board_z`` (a
    :class:`jaxcalli.trajectory.Trajectory`).
    """
    o = options
    T = float(trajectory.duration)
    t = np.linspace(0.0, T, max(int(np.ceil(T / step)), 2) + 1)
    p = np.asarray(trajectory.position(t))
    h = p[:, 2] - float(trajectory.board_z)
    down = h <= 0.0
    # Contact intervals on the samples.
    edges = np.diff(down.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)
    ends = list(np.flatnonzero(edges == -1))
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
        msgs.append(f"stroke {k}: the pen-down path strays {ink * 1e3:.1f} mm from the input (tolerance {o.ink_tolerance * 1e3:.1f} mm)")
    low = np.inf
    for k in range(S - 1):
        sel = (t >= win[k, 3]) & (t <= win[k + 1, 0])
        if sel.any():
            low = min(low, float(h[sel].min()))
    if low < o.clearance:
        msgs.append(f"the brush comes within {low * 1e3:.1f} mm of the board between strokes (clearance {o.clearance * 1e3:.0f} mm)")
    return PlanCheck(
        ok=not msgs,
        contacts=len(intervals),
        strokes=S,
        ink_error=ink,
        ink_error_per_stroke=per,
        min_transit_height=float(low),
        messages=tuple(msgs),
    )
