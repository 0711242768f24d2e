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
otherwise from a speed profile along the stroke: from rest at ``writing_accel`` up to
``writing_speed``, slower through corners (:func:`_corner_speeds`), and back to rest at its end.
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

    Sized for the paper's vehicle (about 1 kg, 40 cm motor to motor, tracked by motion capture,
    brush 0.3 m below it) writing a 1 m character in about a minute and a half: 光's six strokes
    (2.25 m of ink on a 1 m box) take 39 s on the board plus 39 s of descents, lifts, transits
    and hovers (77 s; 成 89 s).

    Attributes:
        writing_speed: top brush speed on the board, m/s (the mean speed of timestamped input).
        writing_accel: acceleration along the stroke when the brush starts, stops and takes a
            corner, m/s^2. The UAV tilts ``a / g`` to accelerate, which moves the tip
            ``L a / g`` (1.5 mm at 0.05 m/s^2 with the 0.3 m brush). 0: constant speed.
        transit_speed: top horizontal speed between strokes at the lift height, m/s.
        transit_accel: acceleration and braking of a transit, m/s^2 (it arrives at rest).
            0: constant speed.
        approach_time: hover above each stroke start after a transit, before the descent, s:
            lets the outer loop's x/y error from the transit die out (the paper's x/y poles
            give a ~1.1 s time constant) so the brush touches down where the stroke starts.
        waypoint_interval: longest time between waypoints near the board (descents, lifts,
            strokes, hovers), s: the spline only fits waypoints, and a long gap lets z ring.
        vertical_speed: top speed of the lift and the descent, m/s.
        vertical_accel: acceleration and braking of the lift and the descent, m/s^2.
            0: constant speed.
        touchdown_speed: descent speed over the last ``touchdown_height`` above the board and
            into the press, m/s (the brush meets the board gently and on time).
        touchdown_height: height above the board where the slow part of the descent starts, m
            (a few times the UAV's z tracking error on the way down).
        lift_height: brush-tip height above the board during transits, m (a few times the
            vehicle's z tracking error near the pad, where ground effect pushes it).
        press_depth: commanded tip depth below the surface while writing, m, when the input
            has no pressure.
        press_min, press_max: depth at pressure 0 and at pressure 1, m.
        min_move_time: shortest time of one lift, descent or transit leg, s.
        dot_time: time the brush stays down on a dot (a one-point stroke), s.
        settle_time: pause above the first stroke before the descent (``approach_time``
            after a transit), after pressing down, before lifting and above each stroke end, s (the brush stops at the ends of a stroke, as a calligrapher's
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
    writing_accel: float = 0.05
    transit_speed: float = 0.25
    transit_accel: float = 0.25
    approach_time: float = 1.5
    waypoint_interval: float = 0.3
    vertical_speed: float = 0.1
    vertical_accel: float = 0.3
    touchdown_speed: float = 0.03
    touchdown_height: float = 0.005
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
                "dot_time", "settle_time", "transit_spacing", "waypoint_interval", "touchdown_speed", "stroke_spacing", "contact_weight", "threshold", "ink_tolerance")
    for name in positive:
        v = getattr(o, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    for name in ("press_depth", "press_min", "press_max", "clearance", "board_z"):
        v = getattr(o, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v)):
            raise InputError(f"{name} must be a finite number, got {v!r}")
    for name in ("writing_accel", "transit_accel", "vertical_accel", "approach_time", "touchdown_height"):
        v = getattr(o, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
            raise InputError(f"{name} must be a number >= 0, got {v!r}")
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


def _ramp_time(d: float, v0: float, v1: float, vmax: float, a: float) -> float:
    """Time to cover ``d`` starting at ``v0`` and ending at ``v1`` with acceleration ``a`` and top speed ``vmax``.

    Needs ``|v1^2 - v0^2| <= 2 a d`` (the node speeds of :func:`_profile_times` satisfy it).
    """
    if d <= 0.0:
        return 0.0
    peak2 = a * d + 0.5 * (v0 * v0 + v1 * v1)  # speed^2 where the accelerating and braking parts meet
    if peak2 <= vmax * vmax:
        vp = np.sqrt(peak2)
        return (2.0 * vp - v0 - v1) / a
    cruise = d - (2.0 * vmax * vmax - v0 * v0 - v1 * v1) / (2.0 * a)
    return (2.0 * vmax - v0 - v1) / a + cruise / vmax


def _profile_times(s: np.ndarray, vcap: np.ndarray, vmax, a: float) -> np.ndarray:
    """Segment times along arc lengths ``s`` (nodes) for a speed profile that starts and ends at rest.

    Speeds at the nodes: at most ``vcap`` (0 at both ends), reached from each other with
    acceleration at most ``a`` (forward and backward pass); between nodes the speed accelerates,
    cruises at ``vmax`` and brakes (:func:`_ramp_time`).
    """
    d = np.diff(s)
    vseg = np.broadcast_to(np.asarray(vmax, dtype=np.float64), d.shape)
    v = np.asarray(vcap, dtype=np.float64).copy()
    v[1:] = np.minimum(v[1:], vseg)
    v[:-1] = np.minimum(v[:-1], vseg)
    v[0] = v[-1] = 0.0
    for i in range(1, v.shape[0]):
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * a * d[i - 1]))
    for i in range(v.shape[0] - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * a * d[i]))
    return np.array([_ramp_time(float(d[i]), float(v[i]), float(v[i + 1]), float(vseg[i]), a) for i in range(d.shape[0])])


def _corner_speeds(tp: np.ndarray, vmax: float, a: float, cut: float) -> np.ndarray:
    """Speed cap at each turning point: the brush takes the corner as an arc that cuts at most ``cut``
    inside it, at centripetal acceleration ``a``: ``v = sqrt(a r)``, ``r = cut / (sec(theta / 2) - 1)``
    for a turn of ``theta``. On a polyline that follows a curve of radius ``R`` within ``cut`` this
    gives about ``sqrt(a R)``, the speed at which the curve itself is taken at ``a``."""
    v = np.full(tp.shape[0], vmax)
    for j in range(1, tp.shape[0] - 1):
        u, w = tp[j] - tp[j - 1], tp[j + 1] - tp[j]
        nu, nw = float(np.hypot(*u)), float(np.hypot(*w))
        if nu <= 0 or nw <= 0:
            continue
        c = float(np.clip(np.dot(u, w) / (nu * nw), -1.0, 1.0))
        half = 0.5 * np.arccos(c)
        sec1 = 1.0 / max(np.cos(half), 1e-9) - 1.0
        if sec1 > 0:
            v[j] = min(vmax, np.sqrt(a * cut / sec1))
    return v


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
        # Straight down or up, with waypoints every `stroke_spacing` (and `waypoint_interval`), all
        # heavy: the xy stays put while the brush is near the board, whatever the transit before
        # or after. From rest to rest at `vertical_accel`; a descent goes through the last
        # `touchdown_height` above the board and the press at `touchdown_speed`.
        if o.vertical_accel <= 0:
            n = max(1, int(np.ceil(abs(z1 - z0) / o.stroke_spacing)))
            dt = move_time(abs(z1 - z0), o.vertical_speed) / n
            for q in range(1, n + 1):
                z = z0 + (z1 - z0) * q / n
                add(xy, z, dt, o.contact_weight, bool(z <= o.board_z), k)
            return
        zs = [z0]
        slow = z1 < z0 and o.touchdown_speed < o.vertical_speed and z0 > o.board_z + o.touchdown_height
        z_slow = o.board_z + o.touchdown_height if slow else z1
        for a_, b_ in ((z0, z_slow), (z_slow, z1)):
            if a_ != b_:
                n = max(1, int(np.ceil(abs(b_ - a_) / o.stroke_spacing)))
                zs += [a_ + (b_ - a_) * q / n for q in range(1, n + 1)]
        zs = np.asarray(zs)
        s = np.abs(zs - z0)
        vseg = np.where(np.minimum(zs[:-1], zs[1:]) < z_slow - 1e-12, o.touchdown_speed, o.vertical_speed) if slow else o.vertical_speed
        for _ in range(4):  # split what is slower than `waypoint_interval`, then time again
            dts = _profile_times(s, np.full(s.shape, np.inf), vseg, o.vertical_accel)
            extra = np.maximum(1, np.ceil(dts / o.waypoint_interval - 1e-9).astype(int))
            if np.all(extra == 1):
                break
            s = np.concatenate([[0.0]] + [s[i] + (s[i + 1] - s[i]) * np.arange(1, e + 1) / e for i, e in enumerate(extra)])
            zs = z0 + np.sign(z1 - z0) * s
            vseg = np.where(np.minimum(zs[:-1], zs[1:]) < z_slow - 1e-12, o.touchdown_speed, o.vertical_speed) if slow else o.vertical_speed
        dts = _profile_times(s, np.full(s.shape, np.inf), vseg, o.vertical_accel)
        dts *= max(1.0, o.min_move_time / max(float(dts.sum()), 1e-12))
        for z, dt in zip(zs[1:], dts, strict=True):
            add(xy, z, float(dt), o.contact_weight, bool(z <= o.board_z), k)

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
            if o.transit_accel > 0:  # from rest to rest: speed up and brake at transit_accel
                dts = _profile_times(d * np.arange(n + 1) / n, np.full(n + 1, o.transit_speed), o.transit_speed, o.transit_accel)
                dts *= max(1.0, o.min_move_time / max(float(dts.sum()), 1e-12))
            else:
                dts = np.full(n, move_time(d, o.transit_speed) / n)
            for j in range(1, n):
                add(prev_xy + (tp[0] - prev_xy) * (j / n), z_lift, dts[j - 1], 1.0, False, -1)
            add(tp[0], z_lift, dts[-1], o.contact_weight, False, k)
        # Hover above the stroke: the transit's tracking error dies out before the descent.
        hover = o.settle_time if prev_xy is None else max(o.settle_time, o.approach_time)
        if hover > 0:
            n = max(1, int(np.ceil(hover / o.waypoint_interval - 1e-9)))
            for _ in range(n):
                add(tp[0], z_lift, hover / n, o.contact_weight, False, k)
        t_above = now
        vertical(tp[0], z_lift, z_write[0], k)
        t_down = now
        if o.settle_time > 0 and idx.shape[0] > 1:  # press, then move
            add(tp[0], z_write[0], o.settle_time, o.contact_weight, True, k)
        # Along the stroke.
        if idx.shape[0] == 1:
            add(tp[0], z_write[0], o.dot_time, o.contact_weight, True, k)
        else:
            # Long segments get intermediate waypoints, so the spline stays on the board and on
            # the line between turning points (it only fits waypoints).
            nodes_xy, nodes_z, nodes_w, seg_of, caps = [tp[0]], [z_write[0]], [o.contact_weight], [], [0.0]
            vcorner = _corner_speeds(tp, o.writing_speed, o.writing_accel, o.threshold) if o.writing_accel > 0 else None
            for j in range(1, idx.shape[0]):
                last = j == idx.shape[0] - 1
                seg = float(np.hypot(*(tp[j] - tp[j - 1])))
                n = max(1, int(np.ceil(seg / o.stroke_spacing)))
                for q in range(1, n + 1):
                    f = q / n
                    nodes_xy.append(tp[j - 1] + f * (tp[j] - tp[j - 1]))
                    nodes_z.append((1 - f) * z_write[j - 1] + f * z_write[j])
                    nodes_w.append(o.contact_weight if (last and q == n) else 1.0)
                    seg_of.append(j - 1)
                    caps.append(o.writing_speed if q < n else (vcorner[j] if vcorner is not None else o.writing_speed))
            seg_of = np.asarray(seg_of)
            if s.t is None and o.writing_accel > 0:
                # The slow parts (starting, stopping, corners) get waypoints at most
                # `waypoint_interval` apart in time too: the spline only fits waypoints, and a long
                # gap between two of them lets z ring above the board.
                for _ in range(4):
                    dts = _profile_times(_arc(np.asarray(nodes_xy)), np.asarray(caps), o.writing_speed, o.writing_accel)
                    extra = np.maximum(1, np.ceil(dts / o.waypoint_interval - 1e-9).astype(int))
                    if np.all(extra == 1):
                        break
                    nxy, nz, nw, nseg, ncap = [nodes_xy[0]], [nodes_z[0]], [nodes_w[0]], [], [caps[0]]
                    for i, e in enumerate(extra):
                        for q in range(1, e + 1):
                            f = q / e
                            nxy.append((1 - f) * nodes_xy[i] + f * nodes_xy[i + 1])
                            nz.append((1 - f) * nodes_z[i] + f * nodes_z[i + 1])
                            nw.append(nodes_w[i + 1] if q == e else 1.0)
                            nseg.append(seg_of[i])
                            ncap.append(caps[i + 1] if q == e else o.writing_speed)
                    nodes_xy, nodes_z, nodes_w, seg_of, caps = nxy, nz, nw, np.asarray(nseg), ncap
            if s.t is not None and time_scale is not None:
                # the writer's rhythm: each turning segment takes its scaled input time
                per = np.diff(s.t[idx]) * time_scale
                counts = np.bincount(seg_of, minlength=idx.shape[0] - 1)
                dts = per[seg_of] / counts[seg_of]
            elif o.writing_accel > 0:
                # start and stop at writing_accel, slow down for the corners
                dts = _profile_times(_arc(np.asarray(nodes_xy)), np.asarray(caps), o.writing_speed, o.writing_accel)
            else:
                dts = np.diff(_arc(np.asarray(nodes_xy))) / o.writing_speed
            # No segment shorter than 1 ms keeps the spline's knots from crowding (input
            # timestamps can be milliseconds apart).
            dts = np.maximum(dts, 1e-3)
            for xy, z, w, dt in zip(nodes_xy[1:], nodes_z[1:], nodes_w[1:], dts, strict=True):
                add(xy, z, float(dt), w, True, k)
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
