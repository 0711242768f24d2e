"""Turning points to 3-D brush-tip waypoints with pen-up transits and initial times.

For each stroke, in writing order: a waypoint above its first point at the lift height, down to
the writing height (``board_z - depth``, brush pressed on the board; the brush hangs on a free
linear bearing, so commanding the tip below the surface presses it without pushing the airframe),
along the stroke through its turning points (with waypoints on the stroke between them, every
``stroke_spacing``: ``PathOptions.follow_stroke``), up at its last point, then across at the lift height to the next
stroke, with intermediate waypoints every ``transit_spacing`` so that the smoothing spline
(it fits the waypoints, it does not interpolate them) stays near the lift height in between.
The trajectory starts above the first stroke and ends above the last one, at rest.

Times come from the input's timestamps where a stroke has them, scaled by one factor per
character so that the mean pen-down speed is ``writing_speed`` (the writer's rhythm is kept);
otherwise from a speed profile along the stroke (:mod:`jaxcalli.path.speed`): from rest at
``writing_accel`` up to ``writing_speed``, slower through corners, and back to rest at its end.
Transits and vertical moves also go from rest to rest (``transit_accel``, ``vertical_accel``);
a descent crosses the last ``touchdown_height`` above the board and presses at
``touchdown_speed``; after each transit the brush hovers ``approach_time`` above the stroke
start. Each leg takes at least ``min_move_time``. An acceleration of 0 gives the constant-speed
timing of the first version (distance / speed).

Why (docs/notes/path-flight.md, measured in jaxcalli.sim): the UAV tilts by ``|a| / g`` to
accelerate, and the brush hangs ``L = 0.3 m`` below it, so every m/s^2 of the plan's pen-down
acceleration moves the ink ``L / g`` = 31 mm; the paper's outer loop settles x/y with a ~1.1 s
time constant, so a transit's tracking error is still there if the brush goes down at once; and
a fast descent makes the smoothing spline overshoot the press and bounce off the board.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .._checks import check_type
from ..errors import InputError
from ..strokes import Character, Stroke
from ..turning import DEFAULT_THRESHOLD, split_and_merge
from .options import PathOptions
from .press import node_depths, press_profiles, profiled
from .speed import arc_length, corner_speeds, profile_times

__all__ = ["Waypoints", "build_waypoints", "turning_indices"]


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

    def retimed(self, times: np.ndarray) -> Waypoints:
        """The same waypoints reached at new ``times`` ``(N,)``; the stroke windows follow."""
        times = np.asarray(times, dtype=np.float64)
        return self._replace(times=times, windows=np.interp(self.windows, self.times, times))


def turning_indices(board: Character, threshold: float = DEFAULT_THRESHOLD) -> list[np.ndarray]:
    """Split-and-merge turning-point indices of every stroke of a character laid out on the board."""
    return [split_and_merge(s.points, threshold) for s in board.strokes]


def _checked_indices(board: Character, indices: Sequence) -> list[np.ndarray]:
    """``indices`` (one array per stroke, strictly increasing integers in ``[0, K)``) or an :class:`InputError`."""
    if isinstance(indices, (str, bytes)) or len(indices) != len(board.strokes):
        raise InputError(f"indices must hold one index array per stroke ({len(board.strokes)}), got {indices!r:.60}")
    out = []
    for k, (s, idx) in enumerate(zip(board.strokes, indices)):
        a = np.asarray(idx)
        n = s.points.shape[0]
        if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu" or a.min() < 0 or a.max() >= n or np.any(np.diff(a) <= 0):
            raise InputError(
                f"indices[{k}] must be strictly increasing integers in [0, {n}) (points of stroke {k}), got {idx!r:.60}"
            )
        out.append(a)
    return out


def _timestamp_scale(board: Character, writing_speed: float) -> float | None:
    """One time scale for the strokes that carry timestamps: their mean speed becomes ``writing_speed``."""
    t_len, t_dur = 0.0, 0.0
    for s in board.strokes:
        if s.t is not None and s.points.shape[0] > 1:
            t_len += arc_length(s.points)[-1]
            t_dur += float(s.t[-1] - s.t[0])
    return (t_len / writing_speed) / t_dur if t_dur > 0 and t_len > 0 else None


class _StrokeNodes(NamedTuple):
    """``K`` waypoints along one stroke (before timing): positions ``(K, 2)`` m, heights ``(K,)`` m,
    weights ``(K,)``, the turning segment of each leg ``(K - 1,)``, speed caps ``(K,)`` m/s, and
    where each lies along the input stroke ``(K,)`` (m of its arc length)."""

    xy: np.ndarray
    z: np.ndarray
    w: np.ndarray
    seg: np.ndarray
    caps: np.ndarray
    at: np.ndarray


def _on_stroke(points: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The points ``(K, 2)`` of the polyline ``points`` at arc lengths ``at`` ``(K,)`` (m)."""
    s = arc_length(points)
    return np.stack([np.interp(at, s, points[:, 0]), np.interp(at, s, points[:, 1])], axis=1)


def _split(n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment ``i`` cut into ``n[i]`` equal parts: per new node ``(segment i, fraction q / n[i] in
    (0, 1], whether it is the segment's end)``, ``sum(n)`` of each, in order."""
    seg = np.repeat(np.arange(n.shape[0]), n)
    q = np.arange(seg.shape[0]) - np.repeat(np.cumsum(n) - n, n) + 1
    return seg, q / n[seg], q == n[seg]


@functools.lru_cache(maxsize=1024)
def _vertical_leg(z0: float, z1: float, o: PathOptions) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The heights and leg times of :meth:`_Builder.vertical` from ``z0`` to ``z1`` (m): the same
    for every stroke that starts (or ends) at one press depth, so computed once per options."""
    if o.vertical_accel <= 0:
        n = max(1, int(np.ceil(abs(z1 - z0) / o.stroke_spacing)))
        dt = max(o.min_move_time, abs(z1 - z0) / o.vertical_speed) / n
        return tuple(z0 + (z1 - z0) * q / n for q in range(1, n + 1)), (dt,) * n
    z_list = [z0]
    slow = z1 < z0 and o.touchdown_speed < o.vertical_speed and z0 > o.board_z + o.touchdown_height
    z_slow = o.board_z + o.touchdown_height if slow else z1
    for a_, b_ in ((z0, z_slow), (z_slow, z1)):
        if a_ != b_:
            n = max(1, int(np.ceil(abs(b_ - a_) / o.stroke_spacing)))
            z_list += [a_ + (b_ - a_) * q / n for q in range(1, n + 1)]
    zs = np.asarray(z_list)
    s = np.abs(zs - z0)

    def speeds(zs):
        return (
            np.where(np.minimum(zs[:-1], zs[1:]) < z_slow - 1e-12, o.touchdown_speed, o.vertical_speed)
            if slow
            else o.vertical_speed
        )

    vseg = speeds(zs)
    for _ in range(4):  # split what is slower than `waypoint_interval`, then time again
        dts = profile_times(s, np.full(s.shape, np.inf), vseg, o.vertical_accel)
        extra = np.maximum(1, np.ceil(dts / o.waypoint_interval - 1e-9).astype(int))
        if np.all(extra == 1):
            break
        s = np.concatenate([[0.0]] + [s[i] + (s[i + 1] - s[i]) * np.arange(1, e + 1) / e for i, e in enumerate(extra)])
        zs = z0 + np.sign(z1 - z0) * s
        vseg = speeds(zs)
    dts = profile_times(s, np.full(s.shape, np.inf), vseg, o.vertical_accel)
    dts *= max(1.0, o.min_move_time / max(float(dts.sum()), 1e-12))
    return tuple(zs[1:].tolist()), tuple(dts.tolist())


class _Builder:
    """Accumulates waypoints in order; one method per kind of leg."""

    def __init__(self, options: PathOptions, time_scale: float | None):
        self.o = options
        self.time_scale = time_scale
        self.now = 0.0
        self.pts: list[tuple[float, float, float]] = []
        self.times: list[float] = []
        self.wts: list[float] = []
        self.down: list[bool] = []
        self.which: list[int] = []

    def add(self, xy, z, dt, w, pen, k) -> None:
        self.now += dt
        self.pts.append((float(xy[0]), float(xy[1]), float(z)))
        self.times.append(self.now)
        self.wts.append(w)
        self.down.append(pen)
        self.which.append(k)

    def add_many(self, xy: np.ndarray, z: np.ndarray, dts: np.ndarray, w: np.ndarray, pen: bool, k) -> None:
        """:meth:`add` of every row of ``xy`` ``(K, 2)`` (m), with heights ``z`` (m), leg times
        ``dts`` (s) and weights ``w``, each ``(K,)``; the times summed one by one, as :meth:`add` does."""
        x, y = xy[:, 0].tolist(), xy[:, 1].tolist()
        z, w = np.asarray(z, np.float64).tolist(), np.asarray(w).tolist()
        times = np.add.accumulate(np.concatenate([[self.now], dts]))[1:].tolist()
        if not len(x) == len(z) == len(w) == len(times):
            raise ValueError(f"add_many: {len(x)} points, {len(z)} heights, {len(w)} weights, {len(times)} times")
        self.pts += zip(x, y, z)
        self.times += times
        self.wts += w
        self.down += [pen] * len(times)
        self.which += [k] * len(times)
        self.now = times[-1] if times else self.now

    def move_time(self, dist: float, speed: float) -> float:
        return max(self.o.min_move_time, dist / speed)

    def transit(self, prev_xy, xy, k) -> None:
        """Across at the lift height to ``xy`` (or the first waypoint, above the first stroke)."""
        o = self.o
        z_lift = o.board_z + o.lift_height
        if prev_xy is None:
            self.add(xy, z_lift, 0.0, o.contact_weight, False, k)
            return
        d = float(np.hypot(*(xy - prev_xy)))
        n = max(1, int(np.ceil(d / o.transit_spacing)))
        if o.transit_accel > 0:  # from rest to rest: speed up and brake at transit_accel
            dts = profile_times(d * np.arange(n + 1) / n, np.full(n + 1, o.transit_speed), o.transit_speed, o.transit_accel)
            # At least min_move_time, as without transit_accel: a stroke that starts where the last
            # one ended has d = 0, and its one zero-time leg would repeat the last waypoint's time.
            total = float(dts.sum())
            dts = dts * (o.min_move_time / total) if 0 < total < o.min_move_time else dts
            dts = dts if total > 0 else np.full(n, o.min_move_time / n)
        else:
            dts = np.full(n, self.move_time(d, o.transit_speed) / n)
        for j in range(1, n):
            self.add(prev_xy + (xy - prev_xy) * (j / n), z_lift, dts[j - 1], 1.0, False, -1)
        self.add(xy, z_lift, dts[-1], o.contact_weight, False, k)

    def hover(self, xy, duration: float, k) -> None:
        """Stay above ``xy`` at the lift height for ``duration`` s (waypoints ``waypoint_interval`` apart)."""
        o = self.o
        if duration > 0:
            n = max(1, int(np.ceil(duration / o.waypoint_interval - 1e-9)))
            for _ in range(n):
                self.add(xy, o.board_z + o.lift_height, duration / n, o.contact_weight, False, k)

    def vertical(self, xy, z0: float, z1: float, k) -> None:
        """Straight down or up, from rest to rest, with heavy waypoints every ``stroke_spacing``
        (and ``waypoint_interval``): the xy stays put while the brush is near the board. A descent
        goes through the last ``touchdown_height`` above the board and the press at ``touchdown_speed``."""
        o = self.o
        for z, dt in zip(*_vertical_leg(float(z0), float(z1), o), strict=True):
            self.add(xy, z, dt, o.contact_weight, z <= o.board_z, k)

    def stroke_nodes(self, points: np.ndarray, idx: np.ndarray, z_write: np.ndarray) -> _StrokeNodes:
        """Waypoints along the turning points ``points[idx]``; long segments get intermediate ones,
        so the spline stays on the board and on the stroke (it only fits waypoints). With
        ``follow_stroke`` they lie on the input stroke, at the share of its arc between the two
        turning points that they have of the chord; else on the chord (the turning points' polygon,
        up to ``threshold`` off a curved stroke)."""
        o = self.o
        tp = points[idx]
        d = tp[1:] - tp[:-1]
        n = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / o.stroke_spacing).astype(int))
        seg, f, end = _split(n)
        caps = np.full(f.shape, float(o.writing_speed))
        if o.writing_accel > 0:
            vcorner = corner_speeds(tp, o.writing_speed, o.writing_accel, o.threshold)
            caps = np.where(end, vcorner[seg + 1], caps)
        s = arc_length(points)[idx]
        at = np.concatenate([s[:1], s[seg] + f * (s[seg + 1] - s[seg])])
        xy = np.concatenate([tp[:1], tp[seg] + f[:, None] * d[seg]])
        return _StrokeNodes(
            _on_stroke(points, at) if o.follow_stroke else xy,
            np.concatenate([z_write[:1], (1 - f) * z_write[seg] + f * z_write[seg + 1]]),
            np.concatenate([[o.contact_weight], np.where(end & (seg == tp.shape[0] - 2), o.contact_weight, 1.0)]),
            seg,
            np.concatenate([[0.0], caps]),
            at,
        )

    def refine_slow_parts(self, points: np.ndarray, nodes: _StrokeNodes) -> _StrokeNodes:
        """The slow parts (starting, stopping, corners) get waypoints at most ``waypoint_interval``
        apart in time too: a long gap between two waypoints lets z ring above the board."""
        o = self.o
        for _ in range(4):
            dts = profile_times(arc_length(nodes.xy), nodes.caps, o.writing_speed, o.writing_accel)
            extra = np.maximum(1, np.ceil(dts / o.waypoint_interval - 1e-9).astype(int))
            if np.all(extra == 1):
                break
            i, f, end = _split(extra)
            at = np.concatenate([nodes.at[:1], (1 - f) * nodes.at[i] + f * nodes.at[i + 1]])
            xy = np.concatenate([nodes.xy[:1], (1 - f)[:, None] * nodes.xy[i] + f[:, None] * nodes.xy[i + 1]])
            nodes = _StrokeNodes(
                _on_stroke(points, at) if o.follow_stroke else xy,
                np.concatenate([nodes.z[:1], (1 - f) * nodes.z[i] + f * nodes.z[i + 1]]),
                np.concatenate([nodes.w[:1], np.where(end, nodes.w[i + 1], 1.0)]),
                nodes.seg[i],
                np.concatenate([nodes.caps[:1], np.where(end, nodes.caps[i + 1], o.writing_speed)]),
                at,
            )
        return nodes

    def stroke_times(self, s: Stroke, idx: np.ndarray, nodes: _StrokeNodes) -> np.ndarray:
        o = self.o
        if s.t is not None and self.time_scale is not None:
            # the writer's rhythm: each turning segment takes its scaled input time
            per = np.diff(s.t[idx]) * self.time_scale
            counts = np.bincount(nodes.seg, minlength=idx.shape[0] - 1)
            dts = per[nodes.seg] / counts[nodes.seg]
        elif o.writing_accel > 0:
            # start and stop at writing_accel, slow down for the corners
            dts = profile_times(arc_length(nodes.xy), nodes.caps, o.writing_speed, o.writing_accel)
        else:
            dts = np.diff(arc_length(nodes.xy)) / o.writing_speed
        # No segment shorter than 1 ms keeps the spline's knots from crowding (input timestamps
        # can be milliseconds apart).
        return np.maximum(dts, 1e-3)

    def along(self, s: Stroke, idx: np.ndarray, tp: np.ndarray, depth: np.ndarray, k, profile: bool) -> None:
        """Along the stroke on the board (a dot stays down ``dot_time``), pressed ``depth`` (per
        stroke point): at every waypoint with a width ``profile``, else at the turning points and
        linearly between them."""
        o = self.o
        z_write = o.board_z - depth[idx]
        if idx.shape[0] == 1:
            self.add(tp[0], z_write[0], o.dot_time, o.contact_weight, True, k)
            return
        nodes = self.stroke_nodes(s.points, idx, z_write)
        if s.t is None and o.writing_accel > 0:
            nodes = self.refine_slow_parts(s.points, nodes)
        if profile:
            nodes = nodes._replace(z=o.board_z - node_depths(s.points, idx, depth, nodes.xy, nodes.seg, nodes.at))
        self.add_many(nodes.xy[1:], nodes.z[1:], self.stroke_times(s, idx, nodes), nodes.w[1:], True, k)


def build_waypoints(board: Character, options: PathOptions = PathOptions(), indices: Sequence | None = None) -> Waypoints:
    """Waypoints, times, weights and pen flags for ``board`` (a character in board metres).

    Args:
        board: the character after :func:`jaxcalli.layout.layout_character`.
        options: see :class:`~jaxcalli.path.PathOptions`.
        indices: per stroke turning-point indices; default :func:`turning_indices`.
    """
    o = check_type(options, PathOptions, "options")
    if not check_type(board, Character, "board").strokes:
        raise InputError(f"{board.name or 'character'}: no strokes")
    indices = turning_indices(board, o.threshold) if indices is None else _checked_indices(board, indices)
    b = _Builder(o, _timestamp_scale(board, o.writing_speed))
    z_lift = o.board_z + o.lift_height
    windows, turning = [], []
    prev_xy = None
    depths, profile = press_profiles(board, o), profiled(board, o)
    for k, (s, idx) in enumerate(zip(board.strokes, indices)):
        idx = np.asarray(idx)
        tp = s.points[idx]
        turning.append(tp)
        z_write = o.board_z - depths[k][idx]
        b.transit(prev_xy, tp[0], k)
        # Hover above the stroke: the transit's tracking error dies out before the descent.
        b.hover(tp[0], o.settle_time if prev_xy is None else max(o.settle_time, o.approach_time), k)
        t_above = b.now
        b.vertical(tp[0], z_lift, z_write[0], k)
        t_down = b.now
        if o.settle_time > 0 and idx.shape[0] > 1:  # press, then move
            b.add(tp[0], z_write[0], o.settle_time, o.contact_weight, True, k)
        b.along(s, idx, tp, depths[k], k, profile)
        if o.settle_time > 0 and idx.shape[0] > 1:  # stop, then lift
            b.add(tp[-1], z_write[-1], o.settle_time, o.contact_weight, True, k)
        t_last = b.now
        b.vertical(tp[-1], z_write[-1], z_lift, k)
        windows.append((t_above, t_down, t_last, b.now))
        if o.settle_time > 0:  # hover: leave the stroke vertically before moving across
            b.add(tp[-1], z_lift, o.settle_time, o.contact_weight, False, k)
        prev_xy = tp[-1]
    return Waypoints(
        points=np.array(b.pts, dtype=np.float64),
        times=np.array(b.times, dtype=np.float64),
        weights=np.array(b.wts, dtype=np.float64),
        pen_down=np.array(b.down, dtype=bool),
        stroke=np.array(b.which, dtype=np.int64),
        windows=np.array(windows, dtype=np.float64),
        turning=tuple(turning),
    )
